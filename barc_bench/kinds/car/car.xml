<!--
  barc-bench 5D car (x, y, theta, v, kappa), realized with MuJoCo elements only.
  The chassis moves on planar joints (slide x, slide y, hinge theta about the rear axle). Speed v and
  steering are integrator-actuator activations: "drive" integrates a_v and holds the forward speed of the
  rear axle with a velocity servo; "steer" integrates the steering-angle rate and holds the front axle's
  steer angle delta with a position servo, so the car's curvature is kappa = tan(delta) / wheelbase.
  Lateral no-slip at both axles comes from velocity servos along each axle (finite gains: the slip and lag
  are the high-fidelity part).

  Only what is not a task number lives here. barc_bench.sim.car.build_car_model writes every task number
  from the task spec (tasks/car.toml and its variants) before compiling: the physics timestep, the
  wheelbase (front_axle position), the chassis mass and yaw inertia, the steering armature, every servo
  gain and activation range, the floor's half-extent and the four arena walls (arena.half_width), and the
  goal disc's radius (goal.pos_tol). Such values are left out below, or 0 where MJCF needs one.
-->
<mujoco model="car">
  <compiler angle="radian" autolimits="true"/>
  <!-- timestep = time.physics_dt (set by build_car_model) -->
  <option integrator="implicitfast" gravity="0 0 0">
    <flag contact="disable"/>
  </option>
  <visual>
    <quality shadowsize="0"/>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.92 0.92 0.92" rgb2="0.82 0.82 0.85" width="512" height="512"/>
    <material name="floor" texture="grid" texrepeat="10 10"/>
    <material name="chassis" rgba="0.9 0.35 0.1 1"/>
    <material name="wheel" rgba="0.1 0.1 0.1 1"/>
    <material name="goal" rgba="0.1 0.75 0.2 0.8"/>
    <material name="arena" rgba="0.8 0.2 0.2 0.5"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 10" dir="0 0 -1" castshadow="false"/>
    <!-- half-extent = arena.half_width (set by build_car_model); 0.1: the rendering grid spacing -->
    <geom name="floor" type="plane" size="0 0 0.1" material="floor"/>
    <!-- build_car_model adds the walls wall_e, wall_w, wall_n, wall_s here (material "arena") -->
    <!-- fixed views sized for car.toml's 5 m arena (videos frame each rollout with a free camera instead:
         barc_bench.envs.car_task.CarTask.video_framing) -->
    <camera name="top" pos="0 0 13" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <camera name="goal_close" pos="0 -3.2 3.2" xyaxes="1 0 0 0 0.7071 0.7071" fovy="45"/>
    <body name="goal" mocap="true" pos="0 0 0.01">
      <!-- radius = goal.pos_tol (set by build_car_model) -->
      <geom name="goal_zone" type="cylinder" size="0 0.005" material="goal"/>
      <geom name="goal_heading" type="box" pos="0.35 0 0" size="0.35 0.04 0.006" material="goal"/>
      <geom name="goal_tip" type="box" pos="0.7 0 0" euler="0 0 0.785" size="0.1 0.1 0.006" material="goal"/>
    </body>
    <body name="chassis" pos="0 0 0.06">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="theta" type="hinge" axis="0 0 1"/>
      <!-- mass = dynamics.chassis_mass, diaginertia = dynamics.chassis_yaw_inertia (set by build_car_model) -->
      <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
      <site name="rear_axle" pos="0 0 0" size="0.02"/>
      <geom name="chassis" type="box" pos="0.125 0 0.03" size="0.3 0.14 0.05" material="chassis" mass="0"/>
      <geom name="rear_wheel_l" type="cylinder" pos="0 0.17 0" zaxis="0 1 0" size="0.09 0.03" material="wheel" mass="0"/>
      <geom name="rear_wheel_r" type="cylinder" pos="0 -0.17 0" zaxis="0 1 0" size="0.09 0.03" material="wheel" mass="0"/>
      <!-- pos = (dynamics.wheelbase, 0, 0); armature = dynamics.steer_inertia (set by build_car_model) -->
      <body name="front_axle">
        <joint name="steer" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="0.01" diaginertia="1e-5 1e-5 1e-5"/>
        <site name="front_axle" pos="0 0 0" size="0.02"/>
        <geom name="front_wheel_l" type="cylinder" pos="0 0.17 0" zaxis="0 1 0" size="0.09 0.03" material="wheel" mass="0"/>
        <geom name="front_wheel_r" type="cylinder" pos="0 -0.17 0" zaxis="0 1 0" size="0.09 0.03" material="wheel" mass="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- ctrl by name (CarPhysics.controls): drive, drive_ff = a_v; steer, steer_ff = steering rate; the
         no-slip servos get 0. Gains (gainprm[0]), biases (biasprm[0:3]) and the activation ranges come from
         [dynamics] (drive_gain, steer_kp, steer_kv, lateral_gain, v_limit, kappa_limit; set by
         build_car_model). -->
    <general name="drive" site="rear_axle" gear="1 0 0 0 0 0" dyntype="integrator" gaintype="fixed"
             biastype="affine" actlimited="true"/>
    <general name="steer" joint="steer" dyntype="integrator" gaintype="fixed" biastype="affine"
             actlimited="true"/>
    <general name="rear_no_slip" site="rear_axle" gear="0 1 0 0 0 0" gaintype="fixed" gainprm="0"
             biastype="affine"/>
    <general name="front_no_slip" site="front_axle" gear="0 1 0 0 0 0" gaintype="fixed" gainprm="0"
             biastype="affine"/>
    <general name="drive_ff" site="rear_axle" gear="1 0 0 0 0 0" gaintype="fixed"/>
    <general name="steer_ff" joint="steer" gaintype="fixed" biastype="affine"/>
  </actuator>
</mujoco>
