<!--
  barc-bench planar quadrotor (x, vx, y, vy, phi, omega) in the MuJoCo x-z plane (the paper's y is MuJoCo z).
  The body moves on slide x, slide z and a hinge about -y, so phi > 0 turns the body x axis towards +z
  (counter-clockwise in the side view) and tilts the thrust towards -x, as in the paper's dynamics
  vxdot = -(Cd_v vx + (T1 + T2) sin phi) / m. Rotor 1 sits at body x = -l, rotor 2 at +l: T2 > T1 spins
  phi up. Linear drag is joint damping (slides: Cd_v, hinge: Cd_phi); RK4 integrates the smooth dynamics.
  There are no physical contacts: collisions are a geometric check of the body disc at every substep.

  Only what is not a task number lives here. barc_bench.sim.quad.build_quad_model writes every task number
  from the task spec (tasks/planar_quad.toml and its variants) before compiling: the physics timestep,
  gravity, mass and inertia, the drag (joint damping), the arm length (arm geom, rotor positions), the hull
  radius (arena.body_radius) and the thrust gains and force limits; and it adds the arena (arena.walls,
  arena.obstacles as cylinders), the goal region (goal.region, a site, so rays pass through it), the side
  camera framing the arena and one rangefinder site + sensor per ray (sensors.count, sensors.max_range).
  Such values are left out below, or 0 where MJCF needs one. All quad geoms stay in the one body "quad":
  a rangefinder never sees the body of its own site.
-->
<mujoco model="planar_quad">
  <compiler angle="radian" autolimits="true"/>
  <!-- timestep = time.physics_dt, gravity = (0, 0, -dynamics.gravity) (set by build_quad_model) -->
  <option integrator="RK4">
    <flag contact="disable"/>
  </option>
  <visual>
    <quality shadowsize="0"/>
    <global offwidth="640" offheight="640"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/>
    <rgba rangefinder="1 0.85 0 1"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="flat" rgb1="0.95 0.95 0.97" rgb2="0.95 0.95 0.97" width="32" height="32"/>
    <material name="frame" rgba="0.15 0.15 0.2 1"/>
    <material name="rotor" rgba="0.9 0.35 0.1 1"/>
    <material name="hull" rgba="0.2 0.4 0.85 0.15"/>
    <material name="wall" rgba="0.35 0.35 0.4 1"/>
    <material name="obstacle" rgba="0.75 0.2 0.2 1"/>
  </asset>
  <worldbody>
    <light name="key" pos="2.5 -10 10" dir="0 1 -1" directional="true" castshadow="false"/>
    <body name="quad">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 0 1"/>
      <joint name="phi" type="hinge" axis="0 -1 0"/>
      <!-- mass = dynamics.mass, diaginertia = dynamics.inertia (set by build_quad_model) -->
      <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
      <camera name="track" mode="trackcom" pos="0 -4 0" xyaxes="1 0 0 0 0 1" fovy="45"/>
      <!-- visual only (mass comes from the inertial, contacts are off). build_quad_model sets the hull's
           radius (arena.body_radius, the collision disc), the arm's half-length and the rotors' x positions
           (dynamics.arm: rotor 1 at -arm, rotor 2 at +arm) -->
      <geom name="hull" type="cylinder" size="0 0.01" zaxis="0 1 0" material="hull" mass="0" contype="0" conaffinity="0"/>
      <geom name="arm" type="box" size="0 0.03 0.02" material="frame" mass="0" contype="0" conaffinity="0"/>
      <geom name="rotor_1" type="box" pos="0 0 0.04" size="0.12 0.05 0.015" material="rotor" mass="0" contype="0" conaffinity="0"/>
      <geom name="rotor_2" type="box" pos="0 0 0.04" size="0.12 0.05 0.015" material="rotor" mass="0" contype="0" conaffinity="0"/>
      <site name="rotor_1" size="0.02"/>
      <site name="rotor_2" size="0.02"/>
    </body>
  </worldbody>
  <actuator>
    <!-- T_i = gain * a_i + bias = (1 + a_i) m g / 2 along the rotor site's z axis (body z). build_quad_model
         sets gain = bias = m g / 2, forcerange = [0, thrust_to_weight m g / 2] and
         ctrlrange = +-barc_bench.sim.quad.ACTION_LIMIT -->
    <general name="thrust_1" site="rotor_1" gear="0 0 1 0 0 0" gaintype="fixed" biastype="affine"/>
    <general name="thrust_2" site="rotor_2" gear="0 0 1 0 0 0" gaintype="fixed" biastype="affine"/>
  </actuator>
</mujoco>
