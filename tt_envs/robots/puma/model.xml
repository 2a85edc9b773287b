<!--
  The paper's 6-DOF PUMA (Table 4), in zero-position notation.

  Every body frame sits at its joint and, at q = 0, is parallel to the world (base) frame, so each
  column of Table 4 reads straight into one body:
    body k "pos"           = Table 4 "Body Vector" of link k-1 (joint k-1 -> joint k), in the parent frame;
    joint k "axis"         = Table 4 "Joint Axis" of link k;
    inertial "pos"         = Table 4 "Joint to CG" of link k;
    inertial "mass"        = Table 4 "Weight" of link k (read as kg);
    inertial "diaginertia" = Table 4 "Moment of Inertia [Ixx Iyy Izz]" of link k (kg m^2, principal axes
                             along the body axes, about the CG);
    site "tool"            = Table 4 "Body Vector" of link 6 (joint 6 -> hand), the tool point.
  Lengths: Table 4 is in inches (17 in = 0.4318 m, the PUMA 560's upper arm); every length below is
  inches x 0.0254 m, e.g. 10 in = 0.254, 17 in = 0.4318, 5 in = 0.127, 9 in = 0.2286, 8 in = 0.2032,
  3 in = 0.0762, 2 in = 0.0508, 1 in = 0.0254.
  Correction: link 3's Table 4 inertia (1.405, 1.585, 0.034) violates Ixx + Izz >= Iyy (not a rigid body;
  MuJoCo rejects it). Iyy is lowered to Ixx + Izz = 1.439 (the smallest one-entry change; see
  tt_envs/robots/puma.py). The tests check every number here against tt_envs/robots/puma.py.

  Joint 1 is at the world origin (the shoulder), gravity is -9.81 along world z; q = 0 has the upper
  arm along +x, the forearm hanging along -z and the hand pointing down (-z).

  Armature (rotor inertia reflected through the gears), not in Table 4: 0.4 kg m^2 on joints 4-6 only.
  The light wrist needs it: the paper's HC derivative gain Kd = 400 N m s/rad acts in joint space, and on
  joint 6's bare 0.01 kg m^2 it gives dt Kd / I = 40 at the 1 ms explicit (Euler) step, where stability
  needs < 2 (measured: HC's wrist oscillates for armature below about 0.2). With 0.4, dt Kd / I = 0.98 on
  the lightest joint, a factor 2 margin; 0.4 is about twice the PUMA 560's reflected wrist-rotor
  inertias (J_m G^2 = 33e-6 x (76.0, 71.9, 76.7)^2 = 0.19, 0.17, 0.19; Armstrong, Khatib and Burdick
  1986, as in Corke's Robotics Toolbox). Joints 1-3 are heavy enough (dt Kd / I <= 0.11) and carry none,
  so the arm's inertia is Table 4's apart from the wrist rotors.
  Joints are unlimited (Table 4 gives no limits; the task stays far from a real PUMA's).
  Torque motors, gear 1: +-300 N m on joints 1-3 (2.5x the 121 N m static gravity torque at joint 2),
  +-60 N m on joints 4-6 (see TORQUE_LIMITS in tt_envs/envs/puma.py, which the tests keep equal).
  MuJoCo's contacts are off: the wall is a penalty contact the environment applies at site "tool";
  the wall geom is visual only (the environment places it from its keywords).
-->
<mujoco model="tt_puma">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <joint type="hinge" damping="0" limited="false"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.35 0.45 0.8 1"/>
    <motor gear="1" ctrllimited="true"/>
  </default>
  <worldbody>
    <light pos="0.5 -1 2" dir="0 0.5 -1" directional="true"/>
    <geom name="pedestal" type="cylinder" size="0.07 0.45" pos="0 0 -0.5" rgba="0.3 0.3 0.3 1"/>
    <!-- link 1: body vector (0, 10, 0) in, CG (0, 5, 0) in, axis (0, 0, 1), 10 kg, I (.230, .005, .230) -->
    <body name="link1" pos="0 0 0">
      <joint name="q1" axis="0 0 1" armature="0"/>
      <inertial pos="0 0.127 0" mass="10" diaginertia="0.230 0.005 0.230"/>
      <geom fromto="0 0 -0.05 0 0 0.05" size="0.075" type="cylinder" rgba="0.3 0.35 0.6 1"/>
      <geom fromto="0 0 0 0 0.254 0" size="0.05"/>
      <!-- link 2: body vector (17, 0, 0) in, CG (8, 2, 0) in, axis (0, 1, 0), 16 kg, I (.069, 1.453, 1.394) -->
      <body name="link2" pos="0 0.254 0">
        <joint name="q2" axis="0 1 0" armature="0"/>
        <inertial pos="0.2032 0.0508 0" mass="16" diaginertia="0.069 1.453 1.394"/>
        <geom fromto="0 0 0 0.4318 0 0" size="0.045"/>
        <!-- link 3: body vector (0, 0, -17) in, CG (0, 0, -9) in, axis (0, 1, 0), 12 kg,
             I (1.405, 1.585 -> 1.439, 0.034): Iyy corrected, see the header -->
        <body name="link3" pos="0.4318 0 0">
          <joint name="q3" axis="0 1 0" armature="0"/>
          <inertial pos="0 0 -0.2286" mass="12" diaginertia="1.405 1.439 0.034"/>
          <geom fromto="0 0 0 0 0 -0.4318" size="0.035"/>
          <!-- link 4: body vector (0, 0, 0), CG (0, 0, -1) in, axis (0, 0, 1), 1 kg, I (.001, .001, .0001) -->
          <body name="link4" pos="0 0 -0.4318">
            <joint name="q4" axis="0 0 1" armature="0.4"/>
            <inertial pos="0 0 -0.0254" mass="1" diaginertia="0.001 0.001 0.0001"/>
            <geom fromto="0 0 0.04 0 0 -0.01" size="0.03" type="cylinder" rgba="0.5 0.55 0.8 1"/>
            <!-- link 5: body vector (0, 0, 0), CG (0, -1, 0) in, axis (0, -1, 0), 1 kg, I (.001, .0001, .001) -->
            <body name="link5" pos="0 0 0">
              <joint name="q5" axis="0 -1 0" armature="0.4"/>
              <inertial pos="0 -0.0254 0" mass="1" diaginertia="0.001 0.0001 0.001"/>
              <geom type="sphere" size="0.032" rgba="0.6 0.6 0.7 1"/>
              <!-- link 6: body vector (0, 0, -5) in (joint 6 -> hand), CG (0, 0, -3) in, axis (0, 0, -1),
                   6 kg, I (.069, .069, .01) -->
              <body name="link6" pos="0 0 0">
                <joint name="q6" axis="0 0 -1" armature="0.4"/>
                <inertial pos="0 0 -0.0762" mass="6" diaginertia="0.069 0.069 0.01"/>
                <geom fromto="0 0 0 0 0 -0.127" size="0.02" rgba="0.8 0.5 0.2 1"/>
                <site name="tool" pos="0 0 -0.127" size="0.012" rgba="1 0.1 0.1 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <!-- Visual-only wall: its -x face is the contact plane; the environment moves it. -->
    <geom name="wall" type="box" size="0.01 0.35 0.4" pos="0.57 0.254 -0.33" rgba="0.6 0.6 0.55 0.6"/>
  </worldbody>
  <actuator>
    <motor name="tau1" joint="q1" ctrlrange="-300 300"/>
    <motor name="tau2" joint="q2" ctrlrange="-300 300"/>
    <motor name="tau3" joint="q3" ctrlrange="-300 300"/>
    <motor name="tau4" joint="q4" ctrlrange="-60 60"/>
    <motor name="tau5" joint="q5" ctrlrange="-60 60"/>
    <motor name="tau6" joint="q6" ctrlrange="-60 60"/>
  </actuator>
</mujoco>
