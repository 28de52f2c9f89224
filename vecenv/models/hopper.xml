<!--
  Hopper-v5 (planar one-legged hopper) for pbac.
  Written for pbac from the published description of Gymnasium's Hopper-v5 model
  (Farama-Foundation/Gymnasium, gymnasium/envs/mujoco/assets/hopper.xml); physically identical:
  same bodies, joints, geoms and actuators in the same order, same options and defaults.
  Visual-only elements (lights, cameras, textures, materials, colours) are left out.
  Target: MuJoCo 2.2.2 (limited / ctrllimited written explicitly; autolimits is off there).
  Coordinates are local (body frames relative to the parent), angles in degrees.
  <size>: capacities only, no effect on the dynamics. MuJoCo 2.2.2's defaults (nconmax 100,
  njmax 500, a 10 MB stack) make every mjData ~12 MB and every mj_resetData clear ~2 MB. Upper
  bounds for this model: at most 8 floor contacts (2 per capsule) + 6 self contacts, i.e. at most
  14 contacts and 8*4 + 6 + 3 = 41 constraint rows (pyramidal condim 3 = 4 rows, condim 1 = 1 row,
  3 limited hinges); peak stack use seen 339 numbers. Exceeding a capacity raises a MuJoCo warning
  that VecEnv treats as a physics fault.
-->
<mujoco model="hopper">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option integrator="RK4" timestep="0.002"/>
  <size nconmax="32" njmax="96" nstack="131072"/>

  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom contype="1" conaffinity="1" condim="1" margin="0.001" solimp="0.8 0.8 0.01" solref="0.02 1"/>
    <motor ctrllimited="true" ctrlrange="-0.4 0.4"/>
  </default>

  <worldbody>
    <geom name="floor" type="plane" pos="0 0 0" size="20 20 0.125" condim="3" conaffinity="1"/>

    <body name="torso" pos="0 0 1.25">
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 -1.25"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 -1.25" ref="1.25"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <geom name="torso_geom" type="capsule" size="0.05 0.2" pos="0 0 0" friction="0.9"/>

      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-150 0"/>
        <geom name="thigh_geom" type="capsule" size="0.05 0.225" pos="0 0 -0.225" friction="0.9"/>

        <body name="leg" pos="0 0 -0.7">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-150 0"/>
          <geom name="leg_geom" type="capsule" size="0.04 0.25" pos="0 0 0" friction="0.9"/>

          <body name="foot" pos="0.13 0 -0.35">
            <joint name="foot_joint" type="hinge" axis="0 -1 0" pos="-0.13 0 0.1" range="-45 45"/>
            <geom name="foot_geom" type="capsule" size="0.06 0.195" pos="-0.065 0 0.1"
                  quat="0.70710678118654757 0 -0.70710678118654757 0" friction="2.0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="thigh_joint" joint="thigh_joint" gear="200" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="leg_joint" joint="leg_joint" gear="200" ctrllimited="true" ctrlrange="-1 1"/>
    <motor name="foot_joint" joint="foot_joint" gear="200" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
