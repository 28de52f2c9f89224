<!--
  Walker2d-v5 (planar two-legged walker) for pbac.
  Written for pbac from the published description of Gymnasium's Walker2d-v5 model
  (Farama-Foundation/Gymnasium, gymnasium/envs/mujoco/assets/walker2d_v5.xml; facts in
  ../shared/spec/environments.md §3.1); physically identical: same bodies, joints, geoms and
  actuators in the same order, same options and defaults. Both feet have friction 1.9 (v5).
  Visual-only elements (lights, cameras, textures, materials, colours) are left out.
  Target: MuJoCo 2.2.2 (limited / ctrllimited written explicitly; autolimits is off there).
  Coordinates are local (body frames relative to the parent), angles in degrees.
  <size>: capacities only, no effect on the dynamics (MuJoCo 2.2.2's defaults make every mjData
  ~12 MB). Upper bounds for this model: robot geoms have conaffinity 0, so the only contacts are
  robot-floor, at most 2 per capsule-plane pair: 7 capsules -> at most 14 contacts. Constraint
  rows: 14 contacts x 4 (pyramidal, condim 3) + 6 limited hinges x 1 = 62. Capacities nconmax 32,
  njmax 128 leave 2x headroom; random-action rollouts peak at 8 contacts, 35 rows and 628
  stack numbers. Exceeding a capacity raises a MuJoCo warning that VecEnv treats
  as a physics fault.
-->
<mujoco model="walker2d">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option integrator="RK4" timestep="0.002"/>
  <size nconmax="32" njmax="128" nstack="131072"/>

  <default>
    <joint armature="0.01" damping="0.1" limited="true"/>
    <geom contype="1" conaffinity="0" condim="3" density="1000" friction="0.7 0.1 0.1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>

  <worldbody>
    <geom name="floor" type="plane" pos="0 0 0" size="40 40 40" condim="3" conaffinity="1"/>

    <body name="torso" pos="0 0 1.25">
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 -1.25"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 -1.25" ref="1.25"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <geom name="torso_geom" type="capsule" size="0.05 0.2" pos="0 0 0" friction="0.9"/>

      <!-- right leg -->
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-150 0"/>
        <geom name="thigh_geom" type="capsule" size="0.05 0.225" pos="0 0 -0.225" friction="0.9"/>
        <body name="leg" pos="0 0 -0.7">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-150 0"/>
          <geom name="leg_geom" type="capsule" size="0.04 0.25" pos="0 0 0" friction="0.9"/>
          <body name="foot" pos="0.2 0 -0.35">
            <joint name="foot_joint" type="hinge" axis="0 -1 0" pos="-0.2 0 0.1" range="-45 45"/>
            <geom name="foot_geom" type="capsule" size="0.06 0.1" pos="-0.1 0 0.1"
                  quat="0.70710678118654757 0 -0.70710678118654757 0" friction="1.9"/>
          </body>
        </body>
      </body>

      <!-- left leg: same placement as the right one -->
      <body name="thigh_left" pos="0 0 -0.2">
        <joint name="thigh_left_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-150 0"/>
        <geom name="thigh_left_geom" type="capsule" size="0.05 0.225" pos="0 0 -0.225"
              friction="0.9"/>
        <body name="leg_left" pos="0 0 -0.7">
          <joint name="leg_left_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-150 0"/>
          <geom name="leg_left_geom" type="capsule" size="0.04 0.25" pos="0 0 0" friction="0.9"/>
          <body name="foot_left" pos="0.2 0 -0.35">
            <joint name="foot_left_joint" type="hinge" axis="0 -1 0" pos="-0.2 0 0.1"
                   range="-45 45"/>
            <geom name="foot_left_geom" type="capsule" size="0.06 0.1" pos="-0.1 0 0.1"
                  quat="0.70710678118654757 0 -0.70710678118654757 0" friction="1.9"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="thigh_joint" joint="thigh_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="leg_joint" joint="leg_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="foot_joint" joint="foot_joint" gear="100" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="thigh_left_joint" joint="thigh_left_joint" gear="100" ctrllimited="true"
           ctrlrange="-1 1"/>
    <motor name="leg_left_joint" joint="leg_left_joint" gear="100" ctrllimited="true"
           ctrlrange="-1 1"/>
    <motor name="foot_left_joint" joint="foot_left_joint" gear="100" ctrllimited="true"
           ctrlrange="-1 1"/>
  </actuator>
</mujoco>
