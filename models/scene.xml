<!--
  Bonnie on a flat floor: the robot of bonnie.xml plus ground, sky, lights and a tracking camera.
  The environment loads this file; bonnie.xml alone has no floor.
-->
<mujoco model="bonnie_scene">
  <include file="bonnie.xml"/>

  <!-- Initial free-camera view: centred on the standing robot (CoM about 0.5 m up). -->
  <statistic center="0 0 0.45" extent="1.2"/>

  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <global azimuth="135" elevation="-15" offwidth="1280" offheight="720"/>
    <quality shadowsize="4096"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.85" rgb2="0.05 0.08 0.12"
             width="512" height="3072"/>
    <!-- 0.5 m checker squares (2 per 1 m texture repeat), so speed and drift read off easily. -->
    <texture name="checker" type="2d" builtin="checker" rgb1="0.25 0.3 0.35"
             rgb2="0.15 0.2 0.25" mark="edge" markrgb="0.7 0.7 0.7" width="256" height="256"/>
    <material name="floor" texture="checker" texuniform="true" texrepeat="1 1"
              reflectance="0.1"/>
  </asset>

  <worldbody>
    <!-- Straight down: a slanted directional light gave shadow acne on the floor (EGL). -->
    <light name="sun" type="directional" pos="0 0 3" dir="0 0 -1" diffuse="0.6 0.6 0.6"
           castshadow="true"/>
    <!--
      Infinite plane (size 0 0 = unbounded for collision; the 0.05 m is the rendering grid).
      It keeps MuJoCo's default contype/conaffinity 1, which is what every robot collision geom
      (conaffinity 1) collides with.
    -->
    <geom name="floor" type="plane" size="0 0 0.05" material="floor"/>
    <!--
      Tracking camera 2.4 m from the robot, in front and to its right, 0.3 m above the CoM,
      looking at it. mode="trackcom" keeps a fixed offset from the subtree CoM of the camera's
      parent; the parent is the world, whose subtree CoM is the robot's CoM because the floor
      is the only other object and it has no mass. Add a massive body to the scene and this
      camera follows the combined CoM instead.
    -->
    <camera name="track" mode="trackcom" pos="1.2 -2.1 0.8"
            xyaxes="0.868 0.496 0 -0.061 0.107 0.992"/>
  </worldbody>
</mujoco>
