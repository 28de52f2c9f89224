<!--
  Meta-World v2 "window" (window-open and window-close) for pbac: the shared Sawyer arm and scene
  (metaworld_sawyer_arm.xml, which says how it was written), the window's frame, its sliding sash
  with the handle, the fixed sash, and the goal site.
  Written from the facts of Meta-World v2's sawyer_xyz/sawyer_window_horizontal.xml,
  objects/assets/window_horiz.xml and window_dependencies.xml (Farama-Foundation/Metaworld at
  fb7ee00e; MIT, "Copyright (c) 2019 Meta-World Team") and ../shared/spec/metaworld.md §4.3, §6.6.
  Physics-only: the window's meshes and its handle's visual copies (class window_base: contype =
  conaffinity = 0, group 1, so no mass and no contacts) are dropped; every collision geom of the
  class window_col (group 4, contype = conaffinity = 1, condim 3, solimp 0.99 0.99 0.01, solref
  0.01 1, no explicit mass: density 1000) is kept with its type, size and pose, so windowb_a's
  mass and inertia are the original's (0.638 kg; tested).
  The body "window" is a mocap body, not a static body: Meta-World moves the window per layout by
  writing the model's body_pos, which one read-only mjModel shared by every env cannot hold; a
  mocap body's position lives in each env's mjData (mocap_pos, kept by checkpoints), written by
  the task's reset. Nothing else changes: MuJoCo 2.2.2 gives a mocap body weld id 0, as a static
  body, so contact filtering is the original's (the frame and the fixed sash never collide with
  the table; the sliding sash can touch the frame and the fixed sash, as in the original, though
  1-2 mm gaps and the joint range keep them apart), the children's kinematics are computed from
  it the same way, and a mocap body has no degrees of freedom. The original's unnamed body with
  childclass window_base between "window" and the sashes (at its parent's origin; it holds the
  frame's geoms) is folded into "window": its geoms are the window's own here.
  Body order after the arm's: window, windowb_a, windowb_b, so qpos[9] / qvel[9] is the sash's
  slide window_slide (axis +x, range [0, 0.2], damping 2, armature 0.001; 0 = closed).
  The sites handleOpenStart and handleCloseStart (the observed handle of window-open and
  window-close) are the original's.
  Checked once against Meta-World's own files (sawyer_window_horizontal.xml with its includes and
  meshes, compiled by MuJoCo 2.2.2, the same weld rewrite, the window moved through body_pos):
  the same windowb_a mass, inertia and inertial frame, the same reset state, and the same
  trajectories over 300-step scripted rollouts that push the sash open or closed against its
  stops; tests/vecenv/metaworld_window_test.cc keeps those fingerprints.
  The site "goal" stays where the model puts it (the goal is per env, in userdata[0..2]).
  <size>: capacities only, no effect on the dynamics; as in metaworld_sawyer_drawer.xml (which
  says why they are not the worst case), more than 10x what the tests measure, and exceeding one
  raises a warning that VecEnv reports as a physics fault instead of dropping contacts silently.
-->
<mujoco model="metaworld_sawyer_window">
  <include file="metaworld_sawyer_arm.xml"/>
  <size nconmax="160" njmax="600" nstack="131072" nuserdata="27"/>

  <default>
    <default class="window_col">
      <geom contype="1" conaffinity="1" condim="3" group="4" solimp="0.99 0.99 0.01"
            solref="0.01 1"/>
      <joint armature="0.001" damping="2" limited="true"/>
    </default>
  </default>

  <worldbody>
    <!-- The window's base, placed per layout by the task (mocap_pos); its frame. -->
    <body name="window" mocap="true" pos="-0.1 0.785 0.202" childclass="window_col">
      <geom type="box" pos="-0.216 0 0" size="0.015 0.03 0.181"/>
      <geom type="box" pos="0 0 -0.192" size="0.25 0.06 0.01"/>
      <geom type="box" pos="0.216 0 0" size="0.015 0.03 0.181"/>
      <geom type="box" pos="0 0 -0.166" size="0.201 0.03 0.015"/>
      <geom type="box" pos="0 0 0.166" size="0.201 0.03 0.015"/>

      <!-- The sliding sash: the handle (two posts on two discs, the bar), the sash's frame and
           pane. -->
      <body name="windowb_a">
        <joint name="window_slide" type="slide" axis="1 0 0" range="0 0.2"/>
        <geom type="cylinder" euler="1.57 0 0" pos="-0.014 -0.028 0.045" size="0.012 0.003"/>
        <geom type="cylinder" euler="1.57 0 0" pos="-0.014 -0.028 -0.045" size="0.012 0.003"/>
        <geom type="capsule" euler="1.57 0 0" pos="-0.014 -0.06 0.045" size="0.008 0.035"/>
        <geom type="capsule" euler="1.57 0 0" pos="-0.014 -0.06 -0.045" size="0.008 0.035"/>
        <geom type="capsule" pos="-0.014 -0.095 0" size="0.008 0.045"/>
        <geom type="box" pos="-0.014 -0.013 0" size="0.014 0.012 0.15"/>
        <geom type="box" pos="-0.19 -0.013 0" size="0.01 0.012 0.15"/>
        <geom type="box" pos="-0.104 -0.013 0.14" size="0.076 0.012 0.01"/>
        <geom type="box" pos="-0.104 -0.013 -0.14" size="0.076 0.012 0.01"/>
        <geom type="box" pos="-0.104 -0.018 0" size="0.076 0.001 0.13"/>
        <geom type="box" pos="-0.104 -0.022 0" size="0.076 0.003 0.005"/>
        <site name="handleOpenStart" pos="-0.04 -0.095 0" size="0.005"/>
        <site name="handleCloseStart" pos="0.01 -0.095 0" size="0.005"/>
      </body>

      <!-- The fixed sash (no joint: welded to the window). -->
      <body name="windowb_b" pos="0.1 0.013 0">
        <geom type="box" pos="0 0 -0.14" size="0.08 0.012 0.01"/>
        <geom type="box" pos="0 0 0.14" size="0.08 0.012 0.01"/>
        <geom type="box" pos="0 -0.005 0" size="0.08 0.001 0.13"/>
        <geom type="box" pos="0 -0.009 0" size="0.08 0.003 0.005"/>
        <geom type="box" pos="-0.09 0 0" size="0.01 0.012 0.15"/>
        <geom type="box" pos="0.09 0 0" size="0.01 0.012 0.15"/>
      </body>
    </body>

    <site name="goal" pos="0 0.7 0.27" size="0.02"/>
  </worldbody>
</mujoco>
