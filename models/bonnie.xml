<!--
  Bonnie: a 10-joint torque-controlled biped, written for the single-rigid-body whole-body
  controller in wbc/.

  No public model of Bonnie exists. Every figure below is either taken from HECTOR (USC Dynamic
  Robotics and Control Lab), the closest published biped with the same leg layout (5 actuated
  joints per leg, line feet), or is an assumption chosen to be plausible at that scale. Each
  number says which it is. HECTOR figures used here: total mass 13.9 kg, joint torque limits
  33.5 N m (67 N m at the knee), toe 0.09 m and heel 0.06 m from the ankle, single-rigid-body
  inertia diag(0.541, 0.520, 0.069) kg m^2.

  Frames and conventions
  - World: z up, gravity -z. Base frame: x forward, y left, z up; its origin is the pelvis point
    midway between the hips, where the IMU sits.
  - Each leg is a serial chain hip_yaw (z) -> hip_roll (x) -> hip_pitch (y) -> knee (y) ->
    ankle (y). Both legs use the same axes, so a mirrored motion of the left leg needs negated
    hip_yaw and hip_roll angles (pitch, knee and ankle keep their sign).
  - In the zero pose the legs hang straight down. Positive rotation about +y swings the distal
    segment backward, so the knee bends forward with knee > 0 and the standing crouch is
    hip_pitch = -0.5, knee = +1.0, ankle = -0.5 rad (foot flat, ankle straight below the hip).
  - Every body frame lies on the axis of the joint that moves it, so the chain is given by the
    body positions alone; wbc/kinematics.py (LegGeometry) holds the same numbers and
    tests/env/test_model.py checks that they agree to 1e-9.
  - Order in qpos / qvel / ctrl: root (7 / 6), then the right leg, then the left leg, each
    hip_yaw, hip_roll, hip_pitch, knee, ankle.

  Geometry from the hip (assumptions, at HECTOR scale):
    hip yaw axis      (0, +-0.09, -0.05) m from the base origin
    hip roll axis     0.03 m below the hip yaw joint
    hip pitch axis    0.03 m below the hip roll axis (0.06 m below hip yaw)
    thigh             0.22 m, hip pitch axis to knee axis
    shank             0.22 m, knee axis to ankle axis
    sole              0.04 m below the ankle axis
  Standing height of the base origin: 0.05 + 0.06 + 2 * 0.22 cos(0.5) + 0.04 = 0.536136 m.

  Masses (assumptions; they add up to HECTOR's 13.9 kg):
    trunk 8.5, and per leg hip yaw link 0.5 + hip roll link 0.5 + thigh 1.0 + shank 0.45 +
    foot 0.25 = 2.7 kg.
  Every body has an explicit <inertial>, so geoms carry no mass (MuJoCo's inertiafromgeom="auto"
  ignores geoms of a body that has one; the visual class also sets density 0).
-->
<mujoco model="bonnie">
  <compiler angle="radian" autolimits="true"/>

  <!-- 1 kHz, the joint-loop rate of HECTOR; implicitfast integrates the joint damping stably. -->
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="bonnie">
      <!--
        Joint dynamics (assumptions: no measured data exists).
        armature: reflected rotor inertia I_rotor N^2 of a geared actuator, taken as 0.01 kg m^2
          for a quasi-direct-drive motor of this torque class; the knee drive has the higher
          reduction (it reaches twice the torque), so its value is doubled to 0.02 kg m^2.
        damping: viscous loss in the gearbox, 0.2 N m s/rad at the hip, more at the knee.
        frictionloss: Coulomb friction of the gearbox, 0.05 N m, small against the 33.5 N m
          limit so that the controller can still move a joint precisely.
      -->
      <joint type="hinge" armature="0.01" damping="0.2" frictionloss="0.05"/>
      <!-- Torque-driven: a motor commands the joint torque directly (gear 1, N m). -->
      <motor gear="1" ctrllimited="true"/>
      <site group="4"/>

      <default class="hip_yaw">
        <joint axis="0 0 1" range="-0.6 0.6"/>
      </default>
      <default class="hip_roll">
        <joint axis="1 0 0" range="-0.4 0.4"/>
      </default>
      <default class="hip_pitch">
        <joint axis="0 1 0" range="-1.6 1.0"/>
      </default>
      <default class="knee">
        <!-- 0 is the straight leg; the knee only bends forward. -->
        <joint axis="0 1 0" range="0.0 2.4" armature="0.02" damping="0.3"/>
      </default>
      <default class="ankle">
        <joint axis="0 1 0" range="-1.0 1.0"/>
      </default>

      <!-- One motor class per torque limit (HECTOR: 33.5 N m, and 67 N m at the knee). -->
      <default class="motor_33p5">
        <motor ctrlrange="-33.5 33.5"/>
      </default>
      <default class="motor_67">
        <motor ctrlrange="-67 67"/>
      </default>

      <!-- Drawn only: no contacts, no mass, viewer group 2. -->
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <!--
        Collides with the world only. contype 0 / conaffinity 1: two robot geoms never
        collide (0 & 1 = 0 both ways), so there is no leg-leg or leg-base self-collision, while
        the floor (contype 1) still collides with every robot geom, which lets a fall touch
        the ground with the trunk or a knee. No <contact><exclude> is needed.
      -->
      <default class="collision">
        <geom group="3" contype="0" conaffinity="1" rgba="0.8 0.3 0.3 0.5"/>
        <!--
          Line foot: a capsule along x, its end centres at the heel (x = -0.06) and the toe
          (x = +0.09) as on HECTOR. Radius 0.015 m (assumption); the axis sits 0.025 m below
          the ankle axis so that the sole (capsule bottom) is 0.04 m below it. A capsule on a
          plane touches along a line and cannot resist a roll moment, which matches the
          controller's foot wrench (f_x, f_y, f_z, tau_z).
          friction: sliding 1.0 (rubber on a floor; the controller assumes 0.5), torsional
          0.02 m and rolling 0.01 (unused with condim 4). priority 1: a contact takes the
          friction of its higher-priority geom, so the foot's value is the foot-floor friction
          (without it MuJoCo takes the larger of the two, and the floor's 1.0 would hide any
          randomized foot friction below 1).
          condim 4 adds torsional friction (0.02 m x normal force per contact) to the sliding
          friction: a real sole is a few centimetres wide and resists pivoting about the
          vertical. With condim 3 the line foot's yaw moment came only from the sliding friction
          at its two ends, and stepping yawed the trunk more (mean yaw-rate error 1.02 against
          0.85 rad/s for the scripted gait).
        -->
        <default class="foot">
          <geom type="capsule" size="0.015" fromto="-0.06 0 -0.025 0.09 0 -0.025" condim="4"
                priority="1" friction="1.0 0.02 0.01" rgba="0.2 0.2 0.2 0.5"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="shell" rgba="0.85 0.86 0.88 1"/>
    <material name="motor" rgba="0.2 0.22 0.25 1"/>
    <material name="link" rgba="0.35 0.55 0.8 1"/>
    <material name="sole" rgba="0.1 0.1 0.1 1"/>
  </asset>

  <worldbody>
    <!--
      Base: trunk and pelvis. At qpos0 (all joints 0, legs straight) the body position below puts
      the soles just on the floor: 0.05 + 0.06 + 0.44 + 0.04 = 0.59 m, so mj_resetData starts
      without penetration. The standing pose is the keyframe "stand".
    -->
    <body name="base" pos="0 0 0.59" childclass="bonnie">
      <freejoint name="root"/>
      <!--
        Trunk: 8.5 kg (assumption: 13.9 kg total less 2 x 2.7 kg of legs), CoM 0.08 m above the
        pelvis. Its inertia is that of a solid 0.12 x 0.08 x 0.37 m box (x, y, z) of that mass:
        a slender column, because HECTOR's small yaw inertia (0.069 kg m^2) leaves little room
        once the legs, 0.09 m either side of the midline, are counted.
        At the stand keyframe the whole robot then has, about its CoM (0.0094, 0, 0.5052) m,
          I = [[0.5420, 0, 0.0350], [0, 0.5122, 0], [0.0350, 0, 0.0717]] kg m^2,
        against HECTOR's diag(0.541, 0.520, 0.069): within 0.2 %, 1.5 % and 3.8 % on the
        diagonal. The x-z product comes from the forward-bent thighs and cannot be cancelled by a
        positive-definite trunk inertia. Two limits set this trade-off:
        - a higher trunk CoM raises the robot's CoM towards 0.55 m but adds m d^2 to I_xx, I_yy:
          with the trunk CoM at 0.16 m the point masses alone give I_xx = 0.61 > 0.541;
        - the legs add 0.036 kg m^2 more to I_xx than to I_yy, so hitting HECTOR's I_yy - I_xx
          needs a trunk with I_yy - I_xx = 0.0145 > its I_zz, which no rigid body has (the
          triangle inequality I_yy <= I_xx + I_zz).
      -->
      <inertial pos="0 0 0.08" mass="8.5" diaginertia="0.1015 0.1072 0.0147"/>
      <!-- IMU at the base origin, axes aligned with the base frame. -->
      <site name="imu" pos="0 0 0" size="0.01"/>
      <geom name="trunk_visual" class="visual" type="box" size="0.07 0.11 0.15" pos="0 0 0.12"
            material="shell"/>
      <geom name="pelvis_visual" class="visual" type="box" size="0.05 0.13 0.025"
            pos="0 0 -0.015" material="motor"/>
      <geom name="trunk_collision" class="collision" type="box" size="0.07 0.11 0.15"
            pos="0 0 0.12"/>

      <!-- ============================ right leg (y < 0) ============================ -->
      <body name="right_hip_yaw_link" pos="0 -0.09 -0.05">
        <!-- 0.5 kg (assumption): the hip roll motor, as a 0.045 m x 0.05 m cylinder. -->
        <inertial pos="0 0 -0.015" mass="0.5" diaginertia="0.00036 0.00036 0.0005"/>
        <joint name="right_hip_yaw" class="hip_yaw"/>
        <geom class="visual" type="cylinder" size="0.03 0.015" pos="0 0 -0.015" material="motor"/>
        <body name="right_hip_roll_link" pos="0 0 -0.03">
          <!-- 0.5 kg (assumption): the hip pitch motor, a cylinder along x. -->
          <inertial pos="0 0 -0.015" mass="0.5" diaginertia="0.0005 0.00036 0.00036"/>
          <joint name="right_hip_roll" class="hip_roll"/>
          <geom class="visual" type="cylinder" size="0.035 0.03" pos="0 0 0" zaxis="1 0 0"
                material="motor"/>
          <body name="right_thigh" pos="0 0 -0.03">
            <!--
              1.0 kg (assumption), CoM 0.07 m down the 0.22 m thigh: the knee motor sits at the
              hip and drives the knee through a linkage, as on HECTOR.
            -->
            <inertial pos="0 0 -0.07" mass="1.0" diaginertia="0.0055 0.0055 0.0012"/>
            <joint name="right_hip_pitch" class="hip_pitch"/>
            <geom class="visual" type="cylinder" size="0.04 0.03" zaxis="0 1 0" material="motor"/>
            <geom class="visual" type="capsule" size="0.025" fromto="0 0 0 0 0 -0.22"
                  material="link"/>
            <geom name="right_thigh_collision" class="collision" type="capsule" size="0.025"
                  fromto="0 0 -0.02 0 0 -0.2"/>
            <body name="right_shank" pos="0 0 -0.22">
              <!-- 0.45 kg (assumption): a slender tube, CoM 0.09 m below the knee. -->
              <inertial pos="0 0 -0.09" mass="0.45" diaginertia="0.0019 0.0019 0.0002"/>
              <joint name="right_knee" class="knee"/>
              <geom class="visual" type="capsule" size="0.018" fromto="0 0 0 0 0 -0.22"
                    material="link"/>
              <geom name="right_shank_collision" class="collision" type="capsule" size="0.018"
                    fromto="0 0 0 0 0 -0.2"/>
              <body name="right_foot" pos="0 0 -0.22">
                <!--
                  0.25 kg (assumption): a 0.17 m x 0.05 m x 0.02 m plate, CoM midway between
                  heel and toe.
                -->
                <inertial pos="0.015 0 -0.03" mass="0.25" diaginertia="0.00006 0.00061 0.00065"/>
                <joint name="right_ankle" class="ankle"/>
                <geom class="visual" type="box" size="0.085 0.025 0.01" pos="0.015 0 -0.03"
                      material="sole"/>
                <geom name="right_foot_collision" class="foot"/>
                <!-- Sole point straight below the ankle axis: the foot frame of the controller. -->
                <site name="right_foot" pos="0 0 -0.04" size="0.01"/>
                <!--
                  Touch volume: covers the capsule's contact line (x from heel to toe plus its
                  radius, +-0.02 m across, +-0.01 m about the sole), so the contact points that
                  MuJoCo puts between the surfaces fall inside it.
                -->
                <site name="right_foot_touch" type="box" size="0.09 0.02 0.01"
                      pos="0.015 0 -0.04" rgba="0.2 0.8 0.2 0.3"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ============================ left leg (y > 0) ============================ -->
      <body name="left_hip_yaw_link" pos="0 0.09 -0.05">
        <inertial pos="0 0 -0.015" mass="0.5" diaginertia="0.00036 0.00036 0.0005"/>
        <joint name="left_hip_yaw" class="hip_yaw"/>
        <geom class="visual" type="cylinder" size="0.03 0.015" pos="0 0 -0.015" material="motor"/>
        <body name="left_hip_roll_link" pos="0 0 -0.03">
          <inertial pos="0 0 -0.015" mass="0.5" diaginertia="0.0005 0.00036 0.00036"/>
          <joint name="left_hip_roll" class="hip_roll"/>
          <geom class="visual" type="cylinder" size="0.035 0.03" pos="0 0 0" zaxis="1 0 0"
                material="motor"/>
          <body name="left_thigh" pos="0 0 -0.03">
            <inertial pos="0 0 -0.07" mass="1.0" diaginertia="0.0055 0.0055 0.0012"/>
            <joint name="left_hip_pitch" class="hip_pitch"/>
            <geom class="visual" type="cylinder" size="0.04 0.03" zaxis="0 1 0" material="motor"/>
            <geom class="visual" type="capsule" size="0.025" fromto="0 0 0 0 0 -0.22"
                  material="link"/>
            <geom name="left_thigh_collision" class="collision" type="capsule" size="0.025"
                  fromto="0 0 -0.02 0 0 -0.2"/>
            <body name="left_shank" pos="0 0 -0.22">
              <inertial pos="0 0 -0.09" mass="0.45" diaginertia="0.0019 0.0019 0.0002"/>
              <joint name="left_knee" class="knee"/>
              <geom class="visual" type="capsule" size="0.018" fromto="0 0 0 0 0 -0.22"
                    material="link"/>
              <geom name="left_shank_collision" class="collision" type="capsule" size="0.018"
                    fromto="0 0 0 0 0 -0.2"/>
              <body name="left_foot" pos="0 0 -0.22">
                <inertial pos="0.015 0 -0.03" mass="0.25" diaginertia="0.00006 0.00061 0.00065"/>
                <joint name="left_ankle" class="ankle"/>
                <geom class="visual" type="box" size="0.085 0.025 0.01" pos="0.015 0 -0.03"
                      material="sole"/>
                <geom name="left_foot_collision" class="foot"/>
                <site name="left_foot" pos="0 0 -0.04" size="0.01"/>
                <site name="left_foot_touch" type="box" size="0.09 0.02 0.01"
                      pos="0.015 0 -0.04" rgba="0.2 0.8 0.2 0.3"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="right_hip_yaw" joint="right_hip_yaw" class="motor_33p5"/>
    <motor name="right_hip_roll" joint="right_hip_roll" class="motor_33p5"/>
    <motor name="right_hip_pitch" joint="right_hip_pitch" class="motor_33p5"/>
    <motor name="right_knee" joint="right_knee" class="motor_67"/>
    <motor name="right_ankle" joint="right_ankle" class="motor_33p5"/>
    <motor name="left_hip_yaw" joint="left_hip_yaw" class="motor_33p5"/>
    <motor name="left_hip_roll" joint="left_hip_roll" class="motor_33p5"/>
    <motor name="left_hip_pitch" joint="left_hip_pitch" class="motor_33p5"/>
    <motor name="left_knee" joint="left_knee" class="motor_67"/>
    <motor name="left_ankle" joint="left_ankle" class="motor_33p5"/>
  </actuator>

  <sensor>
    <!-- IMU at the base origin, in the base (site) frame. -->
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <velocimeter name="imu_vel" site="imu"/>
    <!-- Whole-robot CoM position and velocity in the world frame. -->
    <subtreecom name="com_pos" body="base"/>
    <subtreelinvel name="com_vel" body="base"/>
    <!-- Normal contact force on each sole (N) and the sole point in the world frame (m). -->
    <touch name="right_foot_touch" site="right_foot_touch"/>
    <touch name="left_foot_touch" site="left_foot_touch"/>
    <framepos name="right_foot_pos" objtype="site" objname="right_foot"/>
    <framepos name="left_foot_pos" objtype="site" objname="left_foot"/>
    <!-- Joint encoders. -->
    <jointpos name="right_hip_yaw_pos" joint="right_hip_yaw"/>
    <jointpos name="right_hip_roll_pos" joint="right_hip_roll"/>
    <jointpos name="right_hip_pitch_pos" joint="right_hip_pitch"/>
    <jointpos name="right_knee_pos" joint="right_knee"/>
    <jointpos name="right_ankle_pos" joint="right_ankle"/>
    <jointpos name="left_hip_yaw_pos" joint="left_hip_yaw"/>
    <jointpos name="left_hip_roll_pos" joint="left_hip_roll"/>
    <jointpos name="left_hip_pitch_pos" joint="left_hip_pitch"/>
    <jointpos name="left_knee_pos" joint="left_knee"/>
    <jointpos name="left_ankle_pos" joint="left_ankle"/>
    <jointvel name="right_hip_yaw_vel" joint="right_hip_yaw"/>
    <jointvel name="right_hip_roll_vel" joint="right_hip_roll"/>
    <jointvel name="right_hip_pitch_vel" joint="right_hip_pitch"/>
    <jointvel name="right_knee_vel" joint="right_knee"/>
    <jointvel name="right_ankle_vel" joint="right_ankle"/>
    <jointvel name="left_hip_yaw_vel" joint="left_hip_yaw"/>
    <jointvel name="left_hip_roll_vel" joint="left_hip_roll"/>
    <jointvel name="left_hip_pitch_vel" joint="left_hip_pitch"/>
    <jointvel name="left_knee_vel" joint="left_knee"/>
    <jointvel name="left_ankle_vel" joint="left_ankle"/>
  </sensor>

  <keyframe>
    <!--
      Standing crouch, feet flat under the hips. Base height: 0.536136 m puts the soles exactly
      on the floor; 0.5361 m (0.036 mm into it) makes sure mj_forward reports the contacts.
      Measured: the robot's CoM is then at (0.0094, 0, 0.5052) m and the sole points at
      (-0.0094, -0.09, -0.5052) m (right) and (-0.0094, +0.09, -0.5052) m (left) from it.
      Held by a joint PD alone (kp 100 N m/rad, kd 3 N m s/rad) it settles within 5 s with the
      base 0.5246 m up, the soles 1.1 mm into the floor and the trunk pitched back by 0.115 rad
      (CoM at (-0.026, 0, 0.495) m).
    -->
    <key name="stand"
         qpos="0 0 0.5361 1 0 0 0
               0 0 -0.5 1.0 -0.5
               0 0 -0.5 1.0 -0.5"
         ctrl="0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
