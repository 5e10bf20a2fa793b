<!--
  carsim vehicle: a rear-wheel-drive, Ackermann-steered car-like robot, wheelbase L = 1.0 m.

  Frames: the chassis body frame sits at the rear-axle midpoint, at wheel-centre height,
  x forward, y left, z up. The site `rear_axle` marks it; (x, y, theta) of the paper are the
  position and heading of that site. The front axle is at x = L = 1.0 m.

  Drive: open differential = fixed tendon `differential` (0.5 per rear wheel joint; its rate
  is the mean rear-wheel angular speed), driven by the velocity servo `drive`
  (ctrl = commanded mean wheel speed [rad/s] = u1 / r_eff).

  Steering: steer-by-wire. Each front knuckle has its own position servo, fed with the exact
  Ackermann angle of the bicycle-equivalent command psi (computed in carsim/ackermann.py).
  The knuckle joint ranges and ctrlranges are the Ackermann images of psi = -pi/3 .. pi/3:
    inner wheel  atan(tan(pi/3) / (1 - (W / 2L) tan(pi/3))) = 1.300246404959106 rad (74.50 deg)
    outer wheel  atan(tan(pi/3) / (1 + (W / 2L) tan(pi/3))) = 0.850636750649483 rad (48.74 deg)
  so the bicycle angle recovered from either knuckle is limited to exactly +-pi/3.
  The knuckle hinge axes are vertical through the wheel centres (zero scrub radius, no caster):
  with point-contact (sphere) tyres a steering motion needs no torque against the ground.

  Wheels: sphere collision geoms (one contact point straight below the hub, no scrub torque)
  with visual-only cylinders. See models/README.md for every number and why.
-->
<mujoco model="carsim_car">
  <compiler angle="radian" autolimits="true"/>

  <!-- Euler, not implicitfast: implicit integration of the drive servo's damping is applied
       after the constraint solve, so contact forces are sized for the wrong inertia and the
       driven wheels creep (8.5e-4 m/s per newton of traction, measured). With the explicit
       servo the rolling constraint holds; the gains below respect the explicit stability
       bound (models/README.md). -->
  <option timestep="0.001" integrator="Euler" cone="elliptic" impratio="10"
          noslip_iterations="0"/>

  <default>
    <default class="car">
      <geom contype="2" conaffinity="1"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
        <default class="rim">
          <geom type="cylinder" size="0.15 0.03" zaxis="0 1 0" rgba="0.12 0.12 0.12 1"/>
        </default>
      </default>
      <default class="tyre">
        <!-- Stiff point contact: solref time constant 2 ms = 2 x timestep (the smallest
             MuJoCo allows without being clamped), critical damping; impedance 0.99. -->
        <geom type="sphere" size="0.15" group="3" priority="1" condim="3"
              friction="1.0 0.005 0.0001" solref="0.002 1" solimp="0.99 0.999 0.001 0.5 2"
              rgba="0.9 0.2 0.2 0.3"/>
      </default>
      <default class="spin">
        <joint type="hinge" axis="0 1 0" damping="0" armature="0.0005"/>
      </default>
      <default class="knuckle">
        <joint type="hinge" axis="0 0 1" damping="0" armature="0.002"/>
      </default>
      <default class="steer_servo">
        <position kp="300" kv="6" forcerange="-20 20"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" pos="0 0 0.15" childclass="car">
      <freejoint name="root"/>
      <!-- 20 kg: battery, motors, computer, frame; CoM mid-wheelbase, 5 cm above the hubs. -->
      <inertial pos="0.5 0 0.05" mass="20" diaginertia="0.347 2.84 3.14"/>
      <geom name="chassis_body" type="box" pos="0.5 0 0.05" size="0.65 0.22 0.06"
            rgba="0.2 0.35 0.7 1"/>
      <geom name="chassis_deck" class="visual" type="box" pos="0.35 0 0.13" size="0.3 0.16 0.02"
            rgba="0.85 0.85 0.9 1"/>
      <geom name="heading_marker" class="visual" type="box" pos="1.0 0 0.12" size="0.08 0.04 0.01"
            rgba="1 0.8 0.1 1"/>
      <site name="rear_axle" pos="0 0 0" size="0.03" rgba="1 1 0 1"/>
      <site name="front_axle" pos="1.0 0 0" size="0.03" rgba="0 1 1 1"/>

      <body name="rear_left_wheel" pos="0 0.3 0">
        <inertial pos="0 0 0" mass="0.8" diaginertia="0.00474 0.009 0.00474"/>
        <joint name="rear_left_spin" class="spin" armature="0.006"/>
        <geom name="rear_left_tyre" class="tyre"/>
        <geom name="rear_left_rim" class="rim"/>
        <site name="rear_left_touch" type="sphere" size="0.16" group="4" rgba="0 0 0 0"/>
      </body>
      <body name="rear_right_wheel" pos="0 -0.3 0">
        <inertial pos="0 0 0" mass="0.8" diaginertia="0.00474 0.009 0.00474"/>
        <joint name="rear_right_spin" class="spin" armature="0.006"/>
        <geom name="rear_right_tyre" class="tyre"/>
        <geom name="rear_right_rim" class="rim"/>
        <site name="rear_right_touch" type="sphere" size="0.16" group="4" rgba="0 0 0 0"/>
      </body>

      <body name="front_left_knuckle" pos="1.0 0.3 0">
        <!-- upright + bearing + servo horn: 0.3 kg -->
        <inertial pos="0 0 0" mass="0.3" diaginertia="0.0003 0.0003 0.0003"/>
        <joint name="front_left_steer" class="knuckle"
               range="-0.850636750649483 1.300246404959106"/>
        <geom name="front_left_upright" class="visual" type="box" size="0.02 0.02 0.05"
              pos="0 -0.05 0" rgba="0.6 0.6 0.6 1"/>
        <body name="front_left_wheel" pos="0 0 0">
          <inertial pos="0 0 0" mass="0.8" diaginertia="0.00474 0.009 0.00474"/>
          <joint name="front_left_spin" class="spin"/>
          <geom name="front_left_tyre" class="tyre"/>
          <geom name="front_left_rim" class="rim"/>
          <site name="front_left_touch" type="sphere" size="0.16" group="4" rgba="0 0 0 0"/>
        </body>
      </body>
      <body name="front_right_knuckle" pos="1.0 -0.3 0">
        <inertial pos="0 0 0" mass="0.3" diaginertia="0.0003 0.0003 0.0003"/>
        <joint name="front_right_steer" class="knuckle"
               range="-1.300246404959106 0.850636750649483"/>
        <geom name="front_right_upright" class="visual" type="box" size="0.02 0.02 0.05"
              pos="0 0.05 0" rgba="0.6 0.6 0.6 1"/>
        <body name="front_right_wheel" pos="0 0 0">
          <inertial pos="0 0 0" mass="0.8" diaginertia="0.00474 0.009 0.00474"/>
          <joint name="front_right_spin" class="spin"/>
          <geom name="front_right_tyre" class="tyre"/>
          <geom name="front_right_rim" class="rim"/>
          <site name="front_right_touch" type="sphere" size="0.16" group="4" rgba="0 0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- Open differential: length rate = mean rear-wheel angular speed; a tendon force F
         puts F/2 on each rear wheel, which may turn at different speeds. -->
    <fixed name="differential">
      <joint joint="rear_left_spin" coef="0.5"/>
      <joint joint="rear_right_spin" coef="0.5"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- Velocity servo on the mean rear-wheel speed [rad/s]; kv [N m s/rad]. Explicit
         stability with both wheels spinning free: h kv / (2 (I + armature)) = 1.0 < 2.
         Torque limit (total over both wheels): a geared DC motor's, ~1.5 g of acceleration
         on a 23.6 kg car. -->
    <velocity name="drive" tendon="differential" kv="30" ctrlrange="-40 40"
              forcerange="-40 40"/>
    <position name="steer_left" class="steer_servo" joint="front_left_steer"
              ctrlrange="-0.850636750649483 1.300246404959106"/>
    <position name="steer_right" class="steer_servo" joint="front_right_steer"
              ctrlrange="-1.300246404959106 0.850636750649483"/>
  </actuator>

  <sensor>
    <!-- Measurement block, contiguous (the plant reads it in one slice): pose of the rear
         axle, both knuckle angles, and the chassis z axis (tilt check). -->
    <framepos name="rear_axle_pos" objtype="site" objname="rear_axle"/>
    <framexaxis name="rear_axle_xaxis" objtype="site" objname="rear_axle"/>
    <jointpos name="front_left_steer_pos" joint="front_left_steer"/>
    <jointpos name="front_right_steer_pos" joint="front_right_steer"/>
    <framezaxis name="rear_axle_zaxis" objtype="site" objname="rear_axle"/>
    <!-- Diagnostics -->
    <velocimeter name="rear_axle_vel" site="rear_axle"/>
    <velocimeter name="front_axle_vel" site="front_axle"/>
    <gyro name="rear_axle_gyro" site="rear_axle"/>
    <jointvel name="rear_left_spin_vel" joint="rear_left_spin"/>
    <jointvel name="rear_right_spin_vel" joint="rear_right_spin"/>
    <jointvel name="front_left_spin_vel" joint="front_left_spin"/>
    <jointvel name="front_right_spin_vel" joint="front_right_spin"/>
    <jointvel name="front_left_steer_vel" joint="front_left_steer"/>
    <jointvel name="front_right_steer_vel" joint="front_right_steer"/>
    <tendonvel name="differential_rate" tendon="differential"/>
    <touch name="rear_left_load" site="rear_left_touch"/>
    <touch name="rear_right_load" site="rear_right_touch"/>
    <touch name="front_left_load" site="front_left_touch"/>
    <touch name="front_right_load" site="front_right_touch"/>
    <actuatorfrc name="drive_force" actuator="drive"/>
    <actuatorfrc name="steer_left_force" actuator="steer_left"/>
    <actuatorfrc name="steer_right_force" actuator="steer_right"/>
  </sensor>

  <keyframe>
    <!-- At rest, steering centred; chassis height = settled hub height (0.3 um of tyre
         penetration under the static load; MujocoPlant re-settles at construction). -->
    <key name="home" qpos="0 0 0.1499997 1 0 0 0  0 0  0 0  0 0"/>
  </keyframe>
</mujoco>
