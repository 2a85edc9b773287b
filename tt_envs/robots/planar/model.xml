<!--
  Planar 3-link revolute arm of the paper's 2-D case study (Tables 1-3, Fig. 4).

  The arm moves in the world x-y plane; gravity acts along -y; joints turn about +z. Links point
  along their local +x. Data (checked against tt_envs/robots/planar.py:PlanarArm by the tests):
    lengths 0.6, 0.5, 0.15 m; masses 2.0, 1.5, 0.5 kg; CG at mid-link;
    inertia about the CG: thin rod, I_yy = I_zz = m l^2 / 12, I_xx = 1e-4 kg m^2.
  Rotor inertia (armature) 0.02 kg m^2 on every joint: without it the light wrist (0.0037 kg m^2
  about joint 3) cannot carry a joint-space derivative gain at a 1 ms step.
  Torque motors, gear 1, limited to +-150 N m (about 6x the static gravity torque at the shoulder).
  MuJoCo's contacts are off: the wall is a penalty contact applied by the environment at site "tool";
  the wall and ramp geoms are visual only (placed by the environment from its keywords).
-->
<mujoco model="tt_planar">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 -9.81 0" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0" armature="0.02" limited="false"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.35 0.45 0.8 1"/>
    <motor ctrlrange="-150 150" gear="1"/>
  </default>
  <worldbody>
    <light pos="0.5 0 3" dir="0 0 -1" directional="true"/>
    <geom name="base" type="cylinder" size="0.06 0.03" pos="0 0 -0.04" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0">
      <joint name="q1"/>
      <inertial pos="0.3 0 0" mass="2.0" diaginertia="1e-4 0.06 0.06"/>
      <geom fromto="0 0 0 0.6 0 0" size="0.03"/>
      <body name="link2" pos="0.6 0 0">
        <joint name="q2" range="-2.9 2.9" limited="true"/>
        <inertial pos="0.25 0 0" mass="1.5" diaginertia="1e-4 0.03125 0.03125"/>
        <geom fromto="0 0 0 0.5 0 0" size="0.025"/>
        <body name="link3" pos="0.5 0 0">
          <joint name="q3" range="-2.9 2.9" limited="true"/>
          <inertial pos="0.075 0 0" mass="0.5" diaginertia="1e-4 0.0009375 0.0009375"/>
          <geom fromto="0 0 0 0.15 0 0" size="0.02" rgba="0.8 0.5 0.2 1"/>
          <site name="tool" pos="0.15 0 0" size="0.012" rgba="1 0.1 0.1 1"/>
        </body>
      </body>
    </body>
    <!-- Visual-only surface: the wall face is the geom's -x face; the env moves and sizes these.
         The ramp pieces start off the body frame (pos and quat not identity) on purpose: MuJoCo
         skips the pose of geoms compiled in their body's frame, so moving them later would not show. -->
    <geom name="wall" type="box" size="0.01 0.6 0.08" pos="0.81 0 0" rgba="0.6 0.6 0.55 0.8"/>
    <geom name="ramp_up" type="box" size="0.001 0.001 0.08" pos="0.8 0.1 0" euler="0 0 0.1" rgba="0.7 0.45 0.3 0"/>
    <geom name="ramp_top" type="box" size="0.001 0.001 0.08" pos="0.8 0.1 0" euler="0 0 0.1" rgba="0.7 0.45 0.3 0"/>
    <geom name="ramp_down" type="box" size="0.001 0.001 0.08" pos="0.8 0.1 0" euler="0 0 0.1" rgba="0.7 0.45 0.3 0"/>
  </worldbody>
  <actuator>
    <motor name="tau1" joint="q1"/>
    <motor name="tau2" joint="q2"/>
    <motor name="tau3" joint="q3"/>
  </actuator>
</mujoco>
