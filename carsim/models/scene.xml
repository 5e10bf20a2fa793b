<!--
  carsim scene: the car (car.xml) on a flat checkered floor, with a light and two cameras.
  Open it with:  python -m mujoco.viewer --mjcf models/scene.xml
-->
<mujoco model="carsim_scene">
  <include file="car.xml"/>

  <statistic center="0.5 0 0.3" extent="4"/>

  <visual>
    <global offwidth="1920" offheight="1080" azimuth="-130" elevation="-25"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <map znear="0.01" zfar="200"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0"
             width="512" height="3072"/>
    <texture name="checker" type="2d" builtin="checker" mark="edge" rgb1="0.25 0.3 0.35"
             rgb2="0.15 0.2 0.25" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <!-- texuniform with texrepeat 1: one checker square = 1 m in renders, a handy scale. -->
    <material name="floor" texture="checker" texuniform="true" texrepeat="1 1"
              reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true" diffuse="0.7 0.7 0.7"
           castshadow="false"/>
    <!-- Floor: contype 1 / conaffinity 1; the car's geoms are contype 2 / conaffinity 1, so
         they touch the floor but never each other. -->
    <geom name="floor" type="plane" size="60 60 0.1" material="floor" contype="1"
          conaffinity="1" friction="1.0 0.005 0.0001"/>
    <!-- Chase camera: a world camera in trackcom mode follows the centre of mass of the whole
         scene, which is the car's (the only moving thing), at a fixed offset. -->
    <camera name="chase" mode="trackcom" pos="-3.5 -3.5 2.5" xyaxes="1 -1 0 0.42 0.42 0.8"
            fovy="45"/>
    <!-- Top-down overview of the paper's workspace (the circle of radius 15 m about the
         origin, the parking path in 0 < x < 3, 0 < y < 10). -->
    <camera name="overview" mode="fixed" pos="0 0 42" xyaxes="1 0 0 0 1 0" fovy="50"/>
    <camera name="parking_overview" mode="fixed" pos="1.5 5 16" xyaxes="1 0 0 0 1 0"
            fovy="50"/>
    <!-- A fixed camera that keeps the car in view (targetbody): a stand on the field edge. -->
    <camera name="spectator" mode="targetbody" target="chassis" pos="-18 -18 6" fovy="40"/>
  </worldbody>
</mujoco>
