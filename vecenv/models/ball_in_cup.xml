<!--
  DeepMind Control Suite ball_in_cup (a cup on two slide joints, a ball tied to it by a string)
  for pbac. Written for pbac from the published description of dm_control's suite ball_in_cup
  model (../shared/spec/environments.md §10.1); physically identical. Visual-only elements
  (lights, cameras, materials, site sizes that matter only for rendering) are left out.
  Bodies: world, cup, ball (nbody = 3). Joints: cup_x, cup_z, ball_x, ball_z (nq = nv = 4).
  Target: MuJoCo 2.2.2 (limited / ctrllimited written explicitly; autolimits is off there).
  Options are MuJoCo's defaults: timestep 0.002, Euler, gravity -9.81, contacts on.
  Geom defaults are MuJoCo's (density 1000, friction 1 0.005 0.0001, condim 3,
  contype/conaffinity 1). The string is a spatial tendon ball -> cup with only a length limit
  (range 0..0.3): slack below 0.3 m, taut at it.
  The box site "target" (half-sizes 0.05, 0.006, 0.05) defines the reward region (§10.5).
  <size>: capacities only (no effect on the dynamics), far below MuJoCo 2.2.2's defaults, which
  make every mjData ~12 MB. Upper bounds: 1 ball-floor + 10 cup-floor (2 per capsule) + 5
  ball-cup contacts = 16 contacts, 16*4 (pyramidal condim 3) + 1 (string limit) = 65 rows.
-->
<mujoco model="ball_in_cup">
  <option timestep="0.002" integrator="Euler"/>
  <size nconmax="32" njmax="128" nstack="131072"/>

  <default>
    <motor ctrllimited="true" ctrlrange="-1 1" gear="5"/>
    <default class="cup">
      <joint type="slide" damping="3" stiffness="20" limited="false"/>
      <geom type="capsule" size="0.008"/>
    </default>
  </default>

  <worldbody>
    <geom name="ground" type="plane" pos="0 0 0" size="0.6 0.2 10"/>
    <body name="cup" pos="0 0 0.6" childclass="cup">
      <joint name="cup_x" axis="1 0 0"/>
      <joint name="cup_z" axis="0 0 1"/>
      <geom name="cup_part_0" fromto="-0.05 0 0 -0.05 0 -0.075"/>
      <geom name="cup_part_1" fromto="-0.05 0 -0.075 -0.025 0 -0.1"/>
      <geom name="cup_part_2" fromto="-0.025 0 -0.1 0.025 0 -0.1"/>
      <geom name="cup_part_3" fromto="0.025 0 -0.1 0.05 0 -0.075"/>
      <geom name="cup_part_4" fromto="0.05 0 -0.075 0.05 0 0"/>
      <site name="cup" pos="0 0 -0.108" size="0.005"/>
      <site name="target" type="box" pos="0 0 -0.05" size="0.05 0.006 0.05"/>
    </body>
    <body name="ball" pos="0 0 0.2">
      <joint name="ball_x" type="slide" axis="1 0 0" limited="false"/>
      <joint name="ball_z" type="slide" axis="0 0 1" limited="false"/>
      <geom name="ball" type="sphere" size="0.025"/>
      <site name="ball" size="0.005"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="string" limited="true" range="0 0.3" width="0.003">
      <site site="ball"/>
      <site site="cup"/>
    </spatial>
  </tendon>

  <actuator>
    <motor name="x" joint="cup_x"/>
    <motor name="z" joint="cup_z"/>
  </actuator>
</mujoco>
