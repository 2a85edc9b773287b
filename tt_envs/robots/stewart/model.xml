<!--
  Stewart platform of the paper's parallel case study (Tables 6-7, Eqs. 11-18, Table 8, appendix).

  Geometry (checked against tt_envs/robots/stewart.py:StewartPlatform by the tests; numbers there are
  the source, these are its output to 15 digits):
    base points M_i: radius 1.0 in the plane z = 0 at angles 0, 0, 2pi/3, 2pi/3, 4pi/3, 4pi/3 (Table 7);
    platform points N_i: radius 0.7 in the platform plane at -pi/6, pi/6, pi/2, 5pi/6, 7pi/6, 3pi/2
    (Table 6); the tool point H is the platform centre; home pose H = (0, 0, 1), zero orientation,
    where every leg is 1.13029 m long.

  Topology (UPS legs closed on a free platform):
    platform: a free body (6 DOF), CG at H;
    leg i: a body at M_i whose z axis points along the leg at home, with a universal joint (two
      hinges about its local x and y: the leg cannot spin about its own axis), a child "rod" body
      with a slide joint along z (the prismatic joint; its value is the leg length minus the home
      length 1.13029 m) driven by a force motor, and the site "tip{i}" at the rod's end;
    the spherical joint at N_i: an equality "connect" between tip{i} and the platform site n{i}.
    6 + 6 x 3 = 24 DOF minus 6 x 3 = 18 constraint rows leaves the platform's 6 DOF.

  Masses (the paper gives none). The paper's gains are small (Kp = 100 N per metre of leg-length
  error, Kd = 10): for them to track x = 0.2 (1 + sin(pi t/4)) the moving mass must be light, so
    platform 2.0 kg, a disc of radius 0.7 m: Ixx = Iyy = m r^2/4 = 0.245, Izz = m r^2/2 = 0.49 kg m^2;
    cylinder (lower leg) 0.3 kg, 0.6 m, CG 0.3 m above M_i, thin-rod inertia m l^2/12 = 0.009 kg m^2;
    rod (piston) 0.15 kg, 0.6 m, CG 0.3 m below its tip, m l^2/12 = 0.0045 kg m^2.
  With these the paper's TT gains give the x direction a natural frequency of about 5 rad/s, six
  times the trajectory's pi/4 rad/s. The rods (0.9 kg together) move with the platform, the cylinders
  only swing about M_i: about a third of the effective moving mass is in the legs, enough to matter,
  little enough for the kineto-static laws (which ignore leg dynamics) to stay meaningful.

  Solver. Timestep 1 ms (the 1 kHz inner loop). Newton solver with a tight tolerance (1e-12) and up
  to 50 iterations: the 18 loop-closure rows are a dense coupled system that Newton solves to
  machine precision in a few iterations (PGS/CG would leave the legs' simulated lengths off Eq. 13).
  The connect equalities use solref = (0.004 s, 1): a 4 ms time constant (4 timesteps, twice
  MuJoCo's 2-step stability limit) with critical damping, and solimp = (0.9999, 0.9999, 0.001):
  MuJoCo's largest impedance, i.e. the hardest constraint it offers. Measured over the paper's
  12 s episode under the 10 N contact (tests/test_stewart_env.py): simulated leg lengths equal Eq. 13
  at the platform's pose within 2.6e-6 m during the initial transient and 3e-7 m after it (the
  documented tolerance is 1e-4 m); the leg rates equal J^-1 [v; omega] within the constraints'
  velocity residual, 3.2e-4 m/s in the transient and 3e-5 m/s after it (leg rates reach 0.1 m/s).
  The impedance's softness leaves an acceleration of about 1e-4 of what an unbalanced force would
  cause (tests/test_stewart_kinematics.py, statics). solref 0.002 s halves the length error but
  not the rate residual; 0.004 s keeps a margin on the stability limit. Gravity is off here (the env
  keyword gravity=True sets -9.81 m/s^2 along z and adds leg-space gravity compensation to every
  controller).

  Contact. MuJoCo's collisions are disabled: the plane z = 1 is a penalty contact the environment
  applies at H (F_z = 100 (z - 1), the paper's law); the "plane" geom below is visual only.
  Motors: one per leg, gear 1, +-1000 N (far above the ~10 N per leg the task needs).
-->
<mujoco model="tt_stewart">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 0 0" integrator="Euler" solver="Newton" iterations="50" tolerance="1e-12">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <joint type="hinge" damping="0" armature="0" limited="false"/>
    <geom contype="0" conaffinity="0" rgba="0.35 0.45 0.8 1"/>
    <default class="cylinder">
      <geom type="cylinder" size="0.03" rgba="0.3 0.3 0.35 1"/>
    </default>
    <default class="rod">
      <geom type="capsule" size="0.018" rgba="0.75 0.75 0.8 1"/>
    </default>
    <equality solref="0.004 1" solimp="0.9999 0.9999 0.001"/>
    <motor ctrlrange="-1000 1000" gear="1"/>
    <site size="0.02" rgba="1 0.2 0.2 1"/>
  </default>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="base" type="cylinder" size="1.1 0.01" pos="0 0 -0.01" rgba="0.3 0.3 0.3 1"/>
    <!-- Visual-only plane z = 1: its lower face is the surface (the platform presses it upward). -->
    <geom name="plane" type="box" size="1.2 1.2 0.005" pos="0 0 1.005" rgba="0.6 0.6 0.55 0.35"/>
    <body name="platform" pos="0 0 1">
      <freejoint name="platform"/>
      <inertial pos="0 0 0" mass="2.0" diaginertia="0.245 0.245 0.49"/>
      <geom name="platform" type="cylinder" size="0.7 0.01" rgba="0.8 0.5 0.2 1"/>
      <site name="tool" pos="0 0 0" size="0.03"/>
      <site name="n0" pos="0.606217782649107 -0.35 0"/>
      <site name="n1" pos="0.606217782649107 0.35 0"/>
      <site name="n2" pos="0 0.7 0"/>
      <site name="n3" pos="-0.606217782649107 0.35 0"/>
      <site name="n4" pos="-0.606217782649107 -0.35 0"/>
      <site name="n5" pos="0 -0.7 0"/>
    </body>
    <body name="leg0" pos="1 0 0" zaxis="-0.34838920801885 -0.309653959558926 0.884725598739789">
      <joint name="u0x" axis="1 0 0"/>
      <joint name="u0y" axis="0 1 0"/>
      <inertial pos="0 0 0.3" mass="0.3" diaginertia="0.009 0.009 0.0002"/>
      <geom class="cylinder" fromto="0 0 0 0 0 0.6"/>
      <body name="rod0">
        <joint name="q0" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0.830293959420197" mass="0.15" diaginertia="0.0045 0.0045 0.00005"/>
        <geom class="rod" fromto="0 0 0.530293959420197 0 0 1.1302939594202"/>
        <site name="tip0" pos="0 0 1.1302939594202"/>
      </body>
    </body>
    <body name="leg1" pos="1 0 0" zaxis="-0.34838920801885 0.309653959558926 0.884725598739789">
      <joint name="u1x" axis="1 0 0"/>
      <joint name="u1y" axis="0 1 0"/>
      <inertial pos="0 0 0.3" mass="0.3" diaginertia="0.009 0.009 0.0002"/>
      <geom class="cylinder" fromto="0 0 0 0 0 0.6"/>
      <body name="rod1">
        <joint name="q1" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0.830293959420197" mass="0.15" diaginertia="0.0045 0.0045 0.00005"/>
        <geom class="rod" fromto="0 0 0.530293959420197 0 0 1.1302939594202"/>
        <site name="tip1" pos="0 0 1.1302939594202"/>
      </body>
    </body>
    <body name="leg2" pos="-0.5 0.866025403784439 0" zaxis="0.442362799369894 -0.146886924769203 0.884725598739789">
      <joint name="u2x" axis="1 0 0"/>
      <joint name="u2y" axis="0 1 0"/>
      <inertial pos="0 0 0.3" mass="0.3" diaginertia="0.009 0.009 0.0002"/>
      <geom class="cylinder" fromto="0 0 0 0 0 0.6"/>
      <body name="rod2">
        <joint name="q2" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0.830293959420197" mass="0.15" diaginertia="0.0045 0.0045 0.00005"/>
        <geom class="rod" fromto="0 0 0.530293959420197 0 0 1.1302939594202"/>
        <site name="tip2" pos="0 0 1.1302939594202"/>
      </body>
    </body>
    <body name="leg3" pos="-0.5 0.866025403784439 0" zaxis="-0.0939735913510442 -0.456540884328129 0.884725598739789">
      <joint name="u3x" axis="1 0 0"/>
      <joint name="u3y" axis="0 1 0"/>
      <inertial pos="0 0 0.3" mass="0.3" diaginertia="0.009 0.009 0.0002"/>
      <geom class="cylinder" fromto="0 0 0 0 0 0.6"/>
      <body name="rod3">
        <joint name="q3" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0.830293959420197" mass="0.15" diaginertia="0.0045 0.0045 0.00005"/>
        <geom class="rod" fromto="0 0 0.530293959420197 0 0 1.1302939594202"/>
        <site name="tip3" pos="0 0 1.1302939594202"/>
      </body>
    </body>
    <body name="leg4" pos="-0.5 -0.866025403784438 0" zaxis="-0.0939735913510436 0.456540884328129 0.884725598739789">
      <joint name="u4x" axis="1 0 0"/>
      <joint name="u4y" axis="0 1 0"/>
      <inertial pos="0 0 0.3" mass="0.3" diaginertia="0.009 0.009 0.0002"/>
      <geom class="cylinder" fromto="0 0 0 0 0 0.6"/>
      <body name="rod4">
        <joint name="q4" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0.830293959420197" mass="0.15" diaginertia="0.0045 0.0045 0.00005"/>
        <geom class="rod" fromto="0 0 0.530293959420197 0 0 1.1302939594202"/>
        <site name="tip4" pos="0 0 1.1302939594202"/>
      </body>
    </body>
    <body name="leg5" pos="-0.5 -0.866025403784438 0" zaxis="0.442362799369895 0.146886924769202 0.884725598739789">
      <joint name="u5x" axis="1 0 0"/>
      <joint name="u5y" axis="0 1 0"/>
      <inertial pos="0 0 0.3" mass="0.3" diaginertia="0.009 0.009 0.0002"/>
      <geom class="cylinder" fromto="0 0 0 0 0 0.6"/>
      <body name="rod5">
        <joint name="q5" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0.830293959420197" mass="0.15" diaginertia="0.0045 0.0045 0.00005"/>
        <geom class="rod" fromto="0 0 0.530293959420197 0 0 1.1302939594202"/>
        <site name="tip5" pos="0 0 1.1302939594202"/>
      </body>
    </body>

  </worldbody>
  <equality>
    <connect name="ball0" site1="tip0" site2="n0"/>
    <connect name="ball1" site1="tip1" site2="n1"/>
    <connect name="ball2" site1="tip2" site2="n2"/>
    <connect name="ball3" site1="tip3" site2="n3"/>
    <connect name="ball4" site1="tip4" site2="n4"/>
    <connect name="ball5" site1="tip5" site2="n5"/>
  </equality>
  <actuator>
    <motor name="f0" joint="q0"/>
    <motor name="f1" joint="q1"/>
    <motor name="f2" joint="q2"/>
    <motor name="f3" joint="q3"/>
    <motor name="f4" joint="q4"/>
    <motor name="f5" joint="q5"/>
  </actuator>
</mujoco>
