<!-- A point mass on a rail (barc-bench's example task kind, examples/point_mass/point_mass.py).
     Task numbers (mass, force limit, time step) are written from the spec by the kind's physics builder. -->
<mujoco model="point_mass">
  <option timestep="0.01" integrator="implicitfast"/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="rail" type="box" size="2 0.02 0.01" pos="0 0 -0.06" rgba="0.6 0.6 0.6 1" contype="0" conaffinity="0"/>
    <geom name="goal" type="cylinder" size="0.05 0.001" pos="0 0 -0.049" rgba="0.1 0.8 0.2 1" contype="0" conaffinity="0"/>
    <body name="mass">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom name="mass" type="sphere" size="0.05" mass="1" rgba="0.2 0.4 0.9 1" contype="0" conaffinity="0"/>
    </body>
    <camera name="side" pos="0 -3 0.5" xyaxes="1 0 0 0 0.16 1"/>
  </worldbody>
  <actuator>
    <motor name="force" joint="x" gear="1" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
