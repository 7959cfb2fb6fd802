"""The Bonnie MJCF: names, limits, mass, the stand keyframe, and agreement with wbc.kinematics."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from wbc.kinematics import LEG_JOINT_NAMES, LegGeometry, foot_jacobian, foot_pose

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
SCENE_XML = MODELS_DIR / "scene.xml"
SIDES = ("right", "left")
TORQUE_LIMITS_NM = {
    "hip_yaw": 33.5,
    "hip_roll": 33.5,
    "hip_pitch": 33.5,
    "knee": 67.0,
    "ankle": 33.5,
}
JOINT_RANGES_RAD = {
    "hip_yaw": (-0.6, 0.6),
    "hip_roll": (-0.4, 0.4),
    "hip_pitch": (-1.6, 1.0),
    "knee": (0.0, 2.4),
    "ankle": (-1.0, 1.0),
}
JOINT_AXES = {
    "hip_yaw": (0, 0, 1),
    "hip_roll": (1, 0, 0),
    "hip_pitch": (0, 1, 0),
    "knee": (0, 1, 0),
    "ankle": (0, 1, 0),
}
LINK_BODIES = ("hip_yaw_link", "hip_roll_link", "thigh", "shank", "foot")
LINK_MASSES_KG = (0.5, 0.5, 1.0, 0.45, 0.25)
STAND_JOINTS_RAD = np.array([0.0, 0.0, -0.5, 1.0, -0.5])
GEOMETRY = {"right": LegGeometry.bonnie_right(), "left": LegGeometry.bonnie_left()}


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(SCENE_XML))


def _leg_joints(side: str) -> list[str]:
    return [f"{side}_{name}" for name in LEG_JOINT_NAMES]


def _stand(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    mujoco.mj_forward(model, data)
    return data


def test_total_mass_is_hectors(model: mujoco.MjModel) -> None:
    assert mujoco.mj_getTotalmass(model) == pytest.approx(13.9, abs=1e-9)
    assert model.body("base").mass[0] == pytest.approx(8.5)
    for side in SIDES:
        for body, mass in zip(LINK_BODIES, LINK_MASSES_KG, strict=True):
            assert model.body(f"{side}_{body}").mass[0] == pytest.approx(mass)


def test_named_elements_exist(model: mujoco.MjModel) -> None:
    assert model.joint("root").type == mujoco.mjtJoint.mjJNT_FREE
    assert model.body("base").jntnum[0] == 1
    model.geom("floor")
    assert model.camera("track").mode == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    model.site("imu")
    for side in SIDES:
        for body in LINK_BODIES:
            model.body(f"{side}_{body}")
        model.site(f"{side}_foot")
        model.site(f"{side}_foot_touch")
    sensors = ["imu_gyro", "imu_acc", "imu_quat", "imu_vel", "com_pos", "com_vel"]
    for side in SIDES:
        sensors += [f"{side}_foot_touch", f"{side}_foot_pos"]
        sensors += [f"{joint}_pos" for joint in _leg_joints(side)]
        sensors += [f"{joint}_vel" for joint in _leg_joints(side)]
    for name in sensors:
        model.sensor(name)  # raises KeyError if missing


def test_joint_and_actuator_order(model: mujoco.MjModel) -> None:
    joints = [model.joint(i).name for i in range(model.njnt)]
    assert joints == ["root", *_leg_joints("right"), *_leg_joints("left")]
    actuators = [model.actuator(i).name for i in range(model.nu)]
    assert actuators == _leg_joints("right") + _leg_joints("left")


def test_joints_match_the_spec(model: mujoco.MjModel) -> None:
    for side in SIDES:
        for name in LEG_JOINT_NAMES:
            joint = model.joint(f"{side}_{name}")
            assert joint.type == mujoco.mjtJoint.mjJNT_HINGE
            np.testing.assert_array_equal(joint.axis, JOINT_AXES[name])
            np.testing.assert_allclose(joint.range, JOINT_RANGES_RAD[name])
            assert model.jnt_limited[joint.id]
            assert 0.01 <= model.dof_armature[joint.dofadr[0]] <= 0.02


def test_actuators_are_torque_motors_at_the_limits(model: mujoco.MjModel) -> None:
    for side in SIDES:
        for name in LEG_JOINT_NAMES:
            actuator = model.actuator(f"{side}_{name}")
            assert actuator.trntype == mujoco.mjtTrn.mjTRN_JOINT
            assert actuator.trnid[0] == model.joint(f"{side}_{name}").id
            assert actuator.gear[0] == 1.0
            assert actuator.dyntype == mujoco.mjtDyn.mjDYN_NONE
            assert actuator.gaintype == mujoco.mjtGain.mjGAIN_FIXED
            assert actuator.biastype == mujoco.mjtBias.mjBIAS_NONE
            assert model.actuator_ctrllimited[actuator.id]
            limit = TORQUE_LIMITS_NM[name]
            np.testing.assert_array_equal(actuator.ctrlrange, [-limit, limit])


def test_visual_geoms_never_collide_and_the_robot_has_no_self_collision(
    model: mujoco.MjModel,
) -> None:
    floor = model.geom("floor").id
    robot = [i for i in range(model.ngeom) if i != floor]

    def collides(a: int, b: int) -> bool:
        return bool(
            model.geom_contype[a] & model.geom_conaffinity[b]
            or model.geom_contype[b] & model.geom_conaffinity[a]
        )

    colliding = [i for i in robot if collides(i, floor)]
    names = {model.geom(i).name for i in colliding}
    assert {f"{side}_foot_collision" for side in SIDES} <= names
    assert "trunk_collision" in names
    for i in robot:
        if i not in colliding:
            assert model.geom_group[i] == 2 and model.geom_contype[i] == 0
    for a in robot:
        for b in robot:
            assert not collides(a, b)


def test_stand_keyframe_puts_both_feet_on_the_floor(model: mujoco.MjModel) -> None:
    data = _stand(model)
    floor = model.geom("floor").id
    for side in SIDES:
        assert abs(data.site(f"{side}_foot").xpos[2]) < 2e-3
        foot = model.geom(f"{side}_foot_collision").id
        assert any(
            {contact.geom1, contact.geom2} == {floor, foot} for contact in data.contact[: data.ncon]
        )
    np.testing.assert_array_equal(data.qpos[7:], np.tile(STAND_JOINTS_RAD, 2))
    np.testing.assert_array_equal(data.qvel, 0.0)
    np.testing.assert_array_equal(data.ctrl, 0.0)


def test_sensors_read_the_stand_pose(model: mujoco.MjModel) -> None:
    data = _stand(model)
    np.testing.assert_allclose(data.sensor("imu_quat").data, [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(data.sensor("com_pos").data, data.subtree_com[model.body("base").id])
    for side in SIDES:
        np.testing.assert_allclose(
            data.sensor(f"{side}_foot_pos").data, data.site(f"{side}_foot").xpos
        )
        np.testing.assert_allclose(data.sensor(f"{side}_knee_pos").data, [1.0])


def _random_leg_angles(model: mujoco.MjModel, data: mujoco.MjData,
                       rng: np.random.Generator) -> None:
    """Every leg joint at a uniform draw from its range (into ``data.qpos``)."""
    for side in SIDES:
        for name in LEG_JOINT_NAMES:
            low, high = JOINT_RANGES_RAD[name]
            data.qpos[model.joint(f"{side}_{name}").qposadr[0]] = rng.uniform(low, high)


def test_kinematics_match_mujoco_at_random_poses(model: mujoco.MjModel) -> None:
    """wbc.kinematics in the base frame, rotated and shifted by the base pose, equals MuJoCo."""
    rng = np.random.default_rng(0)
    data = mujoco.MjData(model)
    jacp = np.empty((3, model.nv))
    jacr = np.empty((3, model.nv))
    for _ in range(20):
        data.qpos[:3] = rng.uniform(-1.0, 1.0, 3)
        quat = rng.normal(size=4)
        data.qpos[3:7] = quat / np.linalg.norm(quat)
        _random_leg_angles(model, data, rng)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        p_base_world = data.xpos[model.body("base").id]
        R_base_to_world = data.xmat[model.body("base").id].reshape(3, 3)
        for side in SIDES:
            joints = [model.joint(name) for name in _leg_joints(side)]
            q_leg = np.array([data.qpos[joint.qposadr[0]] for joint in joints])
            dofs = [joint.dofadr[0] for joint in joints]
            site = model.site(f"{side}_foot").id

            p_foot_base, R_foot_to_base = foot_pose(GEOMETRY[side], q_leg)
            np.testing.assert_allclose(
                data.site_xpos[site],
                p_base_world + R_base_to_world @ p_foot_base,
                rtol=0.0,
                atol=1e-9,
            )
            np.testing.assert_allclose(
                data.site_xmat[site].reshape(3, 3),
                R_base_to_world @ R_foot_to_base,
                rtol=0.0,
                atol=1e-9,
            )

            mujoco.mj_jacSite(model, data, jacp, jacr, site)
            J_base = foot_jacobian(GEOMETRY[side], q_leg)
            np.testing.assert_allclose(
                jacp[:, dofs], R_base_to_world @ J_base[:3], rtol=0.0, atol=1e-9
            )
            np.testing.assert_allclose(
                jacr[:, dofs], R_base_to_world @ J_base[3:], rtol=0.0, atol=1e-9
            )


def test_the_estimators_ground_point_is_the_lowest_point_of_mujocos_sole_capsule(
        model: mujoco.MjModel) -> None:
    """The state estimator's ground point of a standing foot (``wbc.estimation.kalman``), from
    the base and foot orientations alone, is where MuJoCo's tilted collision capsule reaches
    lowest: the end centre lower in the world, less the radius, at random poses."""
    import json

    from bonnie_env.robot import model_dir
    from wbc.estimation.kalman import _still_point
    from wbc.locomotion import RobotDescription

    with open(model_dir() / "bonnie_description.json") as file:
        record = RobotDescription.from_dict(json.load(file)).record()
    rng = np.random.default_rng(3)
    data = mujoco.MjData(model)
    out = np.empty(3)
    for _ in range(30):
        quat = np.array([1.0, *rng.normal(scale=0.2, size=3)])
        data.qpos[3:7] = quat / np.linalg.norm(quat)
        _random_leg_angles(model, data, rng)
        mujoco.mj_kinematics(model, data)
        R_base_to_world = data.xmat[model.body("base").id].reshape(3, 3)
        for side in SIDES:
            q_leg = np.array([data.qpos[model.joint(name).qposadr[0]]
                              for name in _leg_joints(side)])
            geom = model.geom(f"{side}_foot_collision")
            radius, half_length = geom.size[0], geom.size[1]
            axis = data.geom_xmat[geom.id].reshape(3, 3)[:, 2]  # a capsule's axis is its z
            ends = data.geom_xpos[geom.id] + np.outer([half_length, -half_length], axis)
            lowest = ends[np.argmin(ends[:, 2])] - [0.0, 0.0, radius]
            _, R_foot_to_base = foot_pose(GEOMETRY[side], q_leg)
            # The readable reference (the function itself where numba is disabled).
            getattr(_still_point, "py_func", _still_point)(R_base_to_world, R_foot_to_base,
                                                           record, out)
            np.testing.assert_allclose(data.site_xpos[model.site(f"{side}_foot").id] + out,
                                       lowest, rtol=0.0, atol=1e-9)
            _still_point(R_base_to_world, R_foot_to_base, record, out)  # the compiled one
            np.testing.assert_allclose(data.site_xpos[model.site(f"{side}_foot").id] + out,
                                       lowest, rtol=0.0, atol=1e-9)


def test_joint_pd_holds_the_stand_pose(model: mujoco.MjModel) -> None:
    """Joint-space PD (kp 100 N m/rad, kd 3 N m s/rad) at the stand pose keeps the robot up."""
    data = _stand(model)
    q_stand = data.qpos[7:].copy()
    height_m = data.qpos[2]
    limit_nm = model.actuator_ctrlrange[:, 1]
    lowest_m = height_m
    for _ in range(round(2.0 / model.opt.timestep)):
        torque = 100.0 * (q_stand - data.qpos[7:]) - 3.0 * data.qvel[6:]
        data.ctrl[:] = np.clip(torque, -limit_nm, limit_nm)
        mujoco.mj_step(model, data)
        lowest_m = min(lowest_m, data.qpos[2])
    assert abs(data.qpos[2] - height_m) < 0.03
    assert height_m - lowest_m < 0.03
    # Upright: the base z axis within 15 degrees of vertical, and both feet bearing weight.
    assert data.xmat[model.body("base").id][8] > np.cos(np.radians(15.0))
    weight_n = mujoco.mj_getTotalmass(model) * 9.81
    touch_n = sum(data.sensor(f"{side}_foot_touch").data[0] for side in SIDES)
    assert touch_n == pytest.approx(weight_n, rel=0.05)
    for side in SIDES:
        assert data.sensor(f"{side}_foot_touch").data[0] > 0.3 * weight_n


def _variant(tmp_path, edit) -> str:
    """A copy of the scene whose bonnie.xml went through ``edit`` (text -> text)."""
    from bonnie_env.robot import model_dir

    for name in ("scene.xml", "bonnie.xml"):
        text = (model_dir() / name).read_text()
        (tmp_path / name).write_text(edit(text) if name == "bonnie.xml" else text)
    return str(tmp_path / "scene.xml")


def test_another_model_of_the_same_topology_is_read_and_walks(tmp_path) -> None:
    """xml_file: shanks 2 cm longer. The description (and so the action layer's kinematics)
    follows the file, and the robot stands and steps on it."""
    import gymnasium as gym

    from bonnie_env.scripted import ScriptedController

    def longer_shanks(text: str) -> str:
        for side in ("right", "left"):
            text = text.replace(f'name="{side}_foot" pos="0 0 -0.22"',
                                f'name="{side}_foot" pos="0 0 -0.24"')
        return text.replace('qpos="0 0 0.5361 1 0 0 0', 'qpos="0 0 0.5537 1 0 0 0')

    env = gym.make("BonnieStand-v1", xml_file=_variant(tmp_path, longer_shanks))
    raw = env.unwrapped
    np.testing.assert_allclose(raw.description.legs[0].p_ankle_shank_m, [0, 0, -0.24])
    obs, _ = env.reset(seed=0)
    for behaviour in ("stand", "step"):
        policy = ScriptedController(behaviour)
        for _ in range(100):
            obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
            assert not terminated, info
    # The action layer's sole points are MuJoCo's for this model too.
    np.testing.assert_allclose(raw.controller.outputs.p_foot_world_m,
                               raw.data.site_xpos[raw.robot.foot_site], atol=1e-3)
    env.close()


def test_a_model_of_another_topology_is_refused(tmp_path) -> None:
    from bonnie_env.env import BonnieEnv

    def tilted_thigh(text: str) -> str:
        return text.replace('<body name="right_thigh" pos="0 0 -0.03">',
                            '<body name="right_thigh" pos="0 0 -0.03" euler="0 0.1 0">')

    with pytest.raises(ValueError, match="right_thigh"):
        BonnieEnv(xml_file=_variant(tmp_path, tilted_thigh))


def test_a_sole_point_off_the_soles_lowest_line_is_refused(tmp_path) -> None:
    """The estimator measures the ground under the capsule sole from the sole point: a site
    that is not on the capsule's lowest line would put the ground at the wrong height."""
    from bonnie_env.env import BonnieEnv

    def raised_site(text: str) -> str:
        return text.replace('<site name="left_foot" pos="0 0 -0.04"',
                            '<site name="left_foot" pos="0 0 -0.03"')

    with pytest.raises(ValueError, match="left_foot must lie on the lowest line"):
        BonnieEnv(xml_file=_variant(tmp_path, raised_site))


def test_the_shipped_description_is_the_models() -> None:
    """models/bonnie_description.json (what a robot loads without MuJoCo) is the MJCF's; after a
    change to bonnie.xml, regenerate it with BonnieModel().description().to_dict()."""
    import json

    from bonnie_env.robot import BonnieModel, model_dir
    from wbc.locomotion import RobotDescription

    with open(model_dir() / "bonnie_description.json") as file:
        shipped = RobotDescription.from_dict(json.load(file)).to_dict()
    assert shipped == BonnieModel().description().to_dict()
