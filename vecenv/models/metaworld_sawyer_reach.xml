<!--
  Meta-World v2 "reach" for pbac: the shared Sawyer arm and scene (metaworld_sawyer_arm.xml,
  which says how it was written and checked), a free cylinder on the table and the goal site.
  Written from Meta-World v2's sawyer_xyz/sawyer_reach_v2.xml and
  objects/assets/block_dependencies.xml (Farama-Foundation/Metaworld at fb7ee00e; MIT,
  "Copyright (c) 2019 Meta-World Team") and ../shared/spec/metaworld.md.
  Body order world .. right_l6, right_hand, hand, rightclaw, rightpad, leftclaw, leftpad, ...,
  mocap (from the arm file), obj, so qpos[0:7] is the arm, qpos[7] r_close, qpos[8] l_close,
  qpos[9:16] the object.
  Checked once against Meta-World's own files (sawyer_reach_v2.xml with its includes and meshes,
  compiled by MuJoCo 2.2.2, the same weld rewrite): the same body masses and inertias, the same
  compiled weld pose at qpos0 and mean inertia, and qpos within 1.4e-14 over 500-step rollouts
  (random actions, the goal space's corners) that leave the gripper clear of the object; with
  the fingers pushing the object around, contact-rich motion drifts apart (the contact order
  differs), by about 1 mm in the hand after 500 steps. tests/vecenv/metaworld_reach_test.cc
  keeps a 200-step fingerprint of that model. Splitting the arm into its own file left the
  compiled model byte for byte the same (its mj_saveModel bytes were compared).
  The site "goal" stays where the model puts it: the goal is drawn per seed and kept in each
  env's mjData (userdata[0..2], see vecenv/tasks/metaworld_sawyer.h; nuserdata="27"), never
  written to the shared model.
  <size>: capacities only, no effect on the dynamics (MuJoCo 2.2.2's defaults make every mjData
  ~12 MB). Upper bound on contacts: the 6 colliding gripper boxes (2 base, 2 claws, 2 pads)
  against the table box and the back wall (y = 0.98 inner face; the mocap box keeps the gripper
  > 0.1 m from the other three walls and 0.9 m above the floor), at most 8 per box-box pair, and
  1 each against the object (box-cylinder, general convex) -> 102; the object against the table,
  the 4 walls (1 each) and the floor (plane-cylinder, 4) -> 9; the claws and pads of one finger
  never reach the other's (>= 18 mm apart when closed). Total 111 contacts; with elliptic cones
  a contact takes condim rows (at most 4), plus 6 weld rows and 9 joint-limit rows: 459 rows.
  nconmax 128, njmax 480 cover the bound. nstack: the Newton solver's stack use grows about
  linearly with the rows (measured 1104 values at 29 rows, the fingers pushing the object in
  tests/vecenv/metaworld_reach_test.cc), so 480 rows need roughly 20k of the 131072. Exceeding a
  capacity raises a MuJoCo warning that VecEnv treats as a physics fault.
-->
<mujoco model="metaworld_sawyer_reach">
  <include file="metaworld_sawyer_arm.xml"/>
  <size nconmax="128" njmax="480" nstack="131072" nuserdata="27"/>

  <worldbody>
    <!-- The reach object: irrelevant to success, shown in the observation. -->
    <body name="obj" pos="0 0.6 0.02">
      <joint name="objjoint" type="free" limited="false" damping="0" armature="0"/>
      <inertial pos="0 0 0" mass="0.75" diaginertia="8.80012e-04 8.80012e-04 8.80012e-04"/>
      <geom name="objGeom" type="cylinder" size="0.02 0.02" contype="1" conaffinity="1"
            condim="4" friction="1 0.1 0.002" solimp="0.99 0.99 0.01" solref="0.01 1"/>
    </body>

    <site name="goal" pos="-0.1 0.8 0.2" size="0.02"/>
  </worldbody>
</mujoco>
