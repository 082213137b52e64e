<!--
  barc-bench 5D car (x, y, theta, v, kappa), realized with MuJoCo elements only.
  The chassis moves on planar joints (slide x, slide y, hinge theta about the rear axle). Speed v and
  steering are integrator-actuator activations: "drive" integrates a_v and holds the forward speed of the
  rear axle with a velocity servo; "steer" integrates the steering-angle rate and holds the front axle's
  steer angle delta with a position servo, so the car's curvature is kappa = tan(delta) / wheelbase.
  Lateral no-slip at both axles comes from velocity servos along each axle (finite gains: the slip and lag
  are the high-fidelity part). Gains, masses, limits and the wheelbase are written from tasks/car.toml by
  barc_bench.sim.car.build_car_model; the values below are placeholders replaced at build time.
-->
<mujoco model="car">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" gravity="0 0 0">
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
    <geom name="floor" type="plane" size="5 5 0.1" material="floor"/>
    <geom name="wall_e" type="box" pos="5 0 0.02" size="0.02 5 0.02" material="arena"/>
    <geom name="wall_w" type="box" pos="-5 0 0.02" size="0.02 5 0.02" material="arena"/>
    <geom name="wall_n" type="box" pos="0 5 0.02" size="5 0.02 0.02" material="arena"/>
    <geom name="wall_s" type="box" pos="0 -5 0.02" size="5 0.02 0.02" material="arena"/>
    <camera name="top" pos="0 0 13" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <camera name="goal_close" pos="0 -3.2 3.2" xyaxes="1 0 0 0 0.7071 0.7071" fovy="45"/>
    <body name="goal" mocap="true" pos="0 0 0.01">
      <geom name="goal_zone" type="cylinder" size="0.1 0.005" material="goal"/>
      <geom name="goal_heading" type="box" pos="0.35 0 0" size="0.35 0.04 0.006" material="goal"/>
      <geom name="goal_tip" type="box" pos="0.7 0 0" euler="0 0 0.785" size="0.1 0.1 0.006" material="goal"/>
    </body>
    <body name="chassis" pos="0 0 0.06">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="theta" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.02 0.02 0.02"/>
      <site name="rear_axle" pos="0 0 0" size="0.02"/>
      <geom name="chassis" type="box" pos="0.125 0 0.03" size="0.3 0.14 0.05" material="chassis" mass="0"/>
      <geom name="rear_wheel_l" type="cylinder" pos="0 0.17 0" zaxis="0 1 0" size="0.09 0.03" material="wheel" mass="0"/>
      <geom name="rear_wheel_r" type="cylinder" pos="0 -0.17 0" zaxis="0 1 0" size="0.09 0.03" material="wheel" mass="0"/>
      <body name="front_axle" pos="0.25 0 0">
        <joint name="steer" type="hinge" axis="0 0 1" armature="0.001"/>
        <inertial pos="0 0 0" mass="0.01" diaginertia="1e-5 1e-5 1e-5"/>
        <site name="front_axle" pos="0 0 0" size="0.02"/>
        <geom name="front_wheel_l" type="cylinder" pos="0 0.17 0" zaxis="0 1 0" size="0.09 0.03" material="wheel" mass="0"/>
        <geom name="front_wheel_r" type="cylinder" pos="0 -0.17 0" zaxis="0 1 0" size="0.09 0.03" material="wheel" mass="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- ctrl = [a_v, steer rate, 0, 0, a_v, steer rate]: the last two are feed-forward terms -->
    <general name="drive" site="rear_axle" gear="1 0 0 0 0 0" dyntype="integrator" gaintype="fixed"
             biastype="affine" gainprm="200" biasprm="0 0 -200" actlimited="true" actrange="-2 2"/>
    <general name="steer" joint="steer" dyntype="integrator" gaintype="fixed" biastype="affine"
             gainprm="50" biasprm="0 -50 0" actlimited="true" actrange="-0.245 0.245"/>
    <general name="rear_no_slip" site="rear_axle" gear="0 1 0 0 0 0" gaintype="fixed" gainprm="0"
             biastype="affine" biasprm="0 0 -400"/>
    <general name="front_no_slip" site="front_axle" gear="0 1 0 0 0 0" gaintype="fixed" gainprm="0"
             biastype="affine" biasprm="0 0 -400"/>
    <general name="drive_ff" site="rear_axle" gear="1 0 0 0 0 0" gaintype="fixed" gainprm="1"/>
    <general name="steer_ff" joint="steer" gaintype="fixed" biastype="affine" gainprm="1" biasprm="0 0 -1"/>
  </actuator>
</mujoco>
