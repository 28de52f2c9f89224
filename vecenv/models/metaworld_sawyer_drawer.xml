<!--
  Meta-World v2 "drawer" (drawer-open and drawer-close) for pbac: the shared Sawyer arm and scene
  (metaworld_sawyer_arm.xml, which says how it was written), the drawer's case and its sliding
  drawer with the handle, and the goal site.
  Written from the facts of Meta-World v2's sawyer_xyz/sawyer_drawer.xml,
  objects/assets/drawer.xml and drawer_dependencies.xml (Farama-Foundation/Metaworld at fb7ee00e;
  MIT, "Copyright (c) 2019 Meta-World Team") and ../shared/spec/metaworld.md §4.3, §6.6.
  Physics-only: the drawer's meshes (visual: contype = conaffinity = 0, group 1, so no mass and no
  contacts; the handle mesh "objGeom" among them) are dropped; every collision geom of the class
  drawer_col (group 4, contype = conaffinity = 1, condim 3, solimp 0.99 0.99 0.01, solref 0.01 1)
  is kept with its size, pose and mass, so drawer_link's inertia is the original's (0.38 kg).
  The body "drawer" is a mocap body, not a static body: Meta-World moves the drawer per layout by
  writing the model's body_pos, which one read-only mjModel shared by every env cannot hold; a
  mocap body's position lives in each env's mjData (mocap_pos, kept by checkpoints), written by
  the task's reset. Nothing else changes: MuJoCo 2.2.2 gives a mocap body weld id 0, as a static
  body, so contact filtering is the original's (the case never collides with the table or the
  floor; drawer_link's geoms can touch the case's, as in the original, though the 2 mm gaps in x
  and z and the joint range keep them apart), its children's kinematics are computed from it the
  same way, and a mocap body has no degrees of freedom. The original's unnamed body between
  "drawer" and drawercase_link (at the origin of its parent, no geoms) is dropped.
  Body order after the arm's: drawer, drawercase_link, drawer_link, so qpos[9] / qvel[9] is the
  drawer's slide goal_slidey (range [-0.16, 0], damping 2, armature 0.001; 0 = closed).
  Checked once against Meta-World's own files (sawyer_drawer.xml with its includes and meshes,
  compiled by MuJoCo 2.2.2, the same weld rewrite, the drawer moved through body_pos): the same
  drawer_link mass, inertia and inertial frame, the same reset state, and the same trajectories
  to all 9 printed digits over 300-step scripted rollouts that push the drawer closed or pull it
  open against its stop (up to 12 contacts); tests/vecenv/metaworld_drawer_test.cc keeps those
  fingerprints.
  The site "goal" stays where the model puts it (the goal is per env, in userdata[0..2]).
  <size>: capacities only, no effect on the dynamics. The gripper's six colliding boxes against
  the drawer's 13 geoms, the table and the back wall have a worst case of several hundred
  contacts, which would make njmax (MuJoCo 2.2.2 allocates njmax^2 values per mjData) far too
  large (~2.9 MB here at 600). The capacities below are more than 10x what the tests measure (at
  most 12 contacts and 50 rows: the scripted policies pressing the fist onto the handle and the
  drawer, random actions into the drawer; tests/vecenv/metaworld_drawer_test.cc checks < 1/4),
  and exceeding one raises a warning that VecEnv reports as a physics fault instead of dropping
  contacts silently.
-->
<mujoco model="metaworld_sawyer_drawer">
  <include file="metaworld_sawyer_arm.xml"/>
  <size nconmax="160" njmax="600" nstack="131072" nuserdata="27"/>

  <default>
    <default class="drawer_col">
      <geom type="box" contype="1" conaffinity="1" condim="3" group="4"
            solimp="0.99 0.99 0.01" solref="0.01 1"/>
    </default>
  </default>

  <worldbody>
    <!-- The drawer's base, placed per layout by the task (mocap_pos). -->
    <body name="drawer" mocap="true" pos="0 0.9 0">
      <body name="drawercase_link" pos="0 0 0.084">
        <geom class="drawer_col" pos="-0.11 0 0" size="0.008 0.1 0.084" mass=".05"/>
        <geom class="drawer_col" pos="0.11 0 0" size="0.008 0.1 0.084" mass=".05"/>
        <geom class="drawer_col" pos="0 0.092 -0.008" size="0.102 0.008 0.076" mass=".05"/>
        <geom class="drawer_col" pos="0 -0.008 -0.07" size="0.102 0.092 0.014" mass=".05"/>
        <geom class="drawer_col" pos="0 0 0.076" size="0.102 0.1 0.008" mass=".05"/>
        <body name="drawer_link" pos="0 -0.01 0.006">
          <joint name="goal_slidey" type="slide" pos="0 0 0" axis="0 1 0" limited="true"
                 range="-0.16 0" damping="2" armature="0.001"/>
          <geom class="drawer_col" pos="0 -0.082 0.008" size="0.1 0.008 0.052" mass=".04"/>
          <geom class="drawer_col" pos="0 0.082 0.008" size="0.1 0.008 0.052" mass=".04"/>
          <geom class="drawer_col" pos="-0.092 0 0.008" size="0.008 0.074 0.052" mass=".04"/>
          <geom class="drawer_col" pos="0.092 0 0.008" size="0.008 0.074 0.052" mass=".04"/>
          <geom class="drawer_col" pos="0 0 -0.052" size="0.1 0.09 0.008" mass=".04"/>
          <!-- The handle: two posts and the bar (the original's eulers, 1.571 and 1.57). -->
          <geom class="drawer_col" type="capsule" euler="1.571 0 0" pos="-0.05 -0.12 0.0"
                size="0.009 0.03" mass=".06"/>
          <geom class="drawer_col" type="capsule" euler="0 1.57 0" pos="0 -0.15 0"
                size="0.009 0.05" mass=".06"/>
          <geom class="drawer_col" type="capsule" euler="1.57 0 0" pos="0.05 -0.12 0"
                size="0.009 0.03" mass=".06"/>
        </body>
      </body>
    </body>

    <site name="goal" pos="0 0.74 0.05" size="0.02"/>
  </worldbody>
</mujoco>
