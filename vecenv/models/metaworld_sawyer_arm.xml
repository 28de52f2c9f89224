<!--
  Meta-World v2's Sawyer arm and scene, shared by every pbac Meta-World model (reach, drawer,
  window): the arm driven by a mocap weld, two gripper servos, the table with its retaining walls
  and the floor. A <mujocoinclude>: each task's model includes it first
  (<include file="metaworld_sawyer_arm.xml"/>), then adds its <size> and its own bodies, so the
  arm's bodies, joints (qpos[0:9]), geoms, the weld and the actuators come first in every model.
  The built-in models are compiled from memory: vecenv::CompileModel puts this file into the
  same MuJoCo virtual file system as the scene, and MuJoCo 2.2.2 resolves <include> there
  (tested in tests/vecenv/model_file_test.cc). A user model_file on disk that includes it needs
  a copy of this file beside it.
  Written for pbac from the facts of Meta-World v2's model files (Farama-Foundation/Metaworld at
  fb7ee00e, metaworld/envs/assets_v2/: sawyer_xyz/sawyer_reach_v2.xml, scene/basic_scene.xml,
  objects/assets/xyz_base.xml and xyz_base_dependencies.xml; MIT, "Copyright (c) 2019 Meta-World
  Team"; the Sawyer link inertials appear to derive from Rethink Robotics' sawyer_description,
  Apache-2.0) and ../shared/spec/metaworld.md §2. Physics-only: no meshes, textures, lights or
  cameras.
  Target: MuJoCo 2.2.2 (limited / ctrllimited written explicitly; autolimits is off there).
  Angles in radians, coordinates local, as in the original.

  What is the same as the original:
  - The compiler's inertia rule (inertiafromgeom auto, inertiagrouprange 4 5) and every moving
    body with its <inertial> as written there: the 7 arm links right_l0 .. right_l6, head,
    screen, right_torso_itb, right_arm_itb, right_l1_2, right_l2_2, right_l4_2, right_hand. The
    hand body has no <inertial> and no geom in groups 4-5 (its rail is visual), so it has no mass;
    each claw's mass comes from its group-4 box at density 1000 (0.0162 kg); the pads are group 1
    and add none (the original's mass="1" on rightpad_geom is ignored by that rule).
  - Joints, axes, ranges, damping (arm 10, gripper 1000) and armature (arm 0.001, gripper 100);
    qpos0 = 0 lies outside right_j1's range [-3.8, -0.5], so that limit is active from the first
    substep of every reset (faithful; the reset's settling steps bring the arm into range).
  - Every colliding geom with its contact parameters: the claws (class base_col), the pads, the
    table's collision box and retaining walls, the floor; solver options.
  - Body order world .. right_l6, right_hand, hand, rightclaw, rightpad, leftclaw, leftpad, ...,
    mocap, then the task's bodies, so qpos[0:7] is the arm, qpos[7] r_close, qpos[8] l_close,
    qpos[9:] the task object's joint.
  What is left out or changed, none of it with an effect on the dynamics except the last item:
  - Bodies welded to the world (base, controller_box, pedestal_feet, torso, pedestal,
    right_arm_base_link: all at the origin, none colliding) are dropped and right_l0 hangs from
    the world at their (0, 0, 0.08). The table and walls are world geoms instead of the bodies
    tablelink and RetainingWall (world-fixed too, positions folded in).
  - Bodies of zero mass on moving links (head_camera, right_hand_camera, right_wrist) and
    geoms with contype = conaffinity = 0 (visual meshes, the transparent link cylinders, the
    rail, the mocap's sphere; l6's mesh, contype 4 / conaffinity 2, matches no geom in this
    scene) are dropped, as are sites and cameras nothing reads.
  - The gripper base's collision mesh (eGripperBase.stl on right_hand, contype = conaffinity = 1,
    condim 3; MuJoCo collides with its convex hull) is approximated by two boxes whose union is
    the hull's octagonal cross-section as a cross: "gripper_base_x" spans the hull's whole x
    range [-0.0244, 0.0415] at |y| <= 0.030, "gripper_base_y" its whole y range +-0.0528 at
    x in [-0.0215, 0.0275], both over the hull's z range [0.0275, 0.0809] in right_hand's frame
    (mesh vertices + its geom pos (0, 0, 0.03)). Measured from the STL: hull volume 2.69e-4 m^3,
    the union 3.3e-4 m^3 (a single bounding box would be 3.72e-4); the union errs outward by at
    most ~7 mm at the cut corners and ~8 mm at the hull's tapered top (z > 0.07). It sits 4 to
    9 cm above the hand origin, on the side away from the fingertips, and touched nothing in the
    reach model's probes (the arm cannot bring it to the back wall: at low heights the hand stops
    near y = 0.89, in Meta-World's model as in this one).
  Each task model's header says how it was checked against Meta-World's own files.
-->
<mujocoinclude>
  <compiler angle="radian" coordinate="local" inertiafromgeom="auto" inertiagrouprange="4 5"/>
  <option timestep="0.0025" iterations="50" tolerance="1e-10" solver="Newton" jacobian="dense"
          cone="elliptic"/>

  <default>
    <default class="arm">
      <joint type="hinge" pos="0 0 0" axis="0 0 1" limited="true" damping="10" armature="0.001"/>
    </default>
    <default class="gripper">
      <joint type="slide" pos="0 0 0" axis="0 1 0" limited="true" damping="1000" armature="100"/>
      <position kp="400" ctrllimited="true" ctrlrange="-1 1"/>
    </default>
    <!-- Meta-World's base_col: group 4, so the claws carry mass (density 1000). -->
    <default class="claw">
      <geom type="box" size="0.045 0.003 0.015" contype="1" conaffinity="1" condim="4" group="4"
            margin="0.001" solimp="0.8 0.9 0.01" solref="0.02 1"/>
    </default>
    <!-- The pads: group 1 (the arm's class default), so no mass. -->
    <default class="pad">
      <geom type="box" size="0.045 0.003 0.015" contype="1" conaffinity="1" condim="4" group="1"
            margin="0.001" solimp="0.95 0.99 0.01" solref="0.01 1" friction="2 0.1 0.002"/>
    </default>
    <default class="gripper_base">
      <geom type="box" contype="1" conaffinity="1" condim="3" group="1"/>
    </default>
    <default class="scene">
      <geom type="box" contype="0" conaffinity="1" condim="3"/>
    </default>
  </default>

  <worldbody>
    <geom name="floor" type="plane" pos="0 0 -0.913" size="4 4 0.1" contype="1" conaffinity="1"
          condim="3"/>
    <!-- The table's collision box (top face at z = 0) and the four retaining walls. -->
    <geom name="table" class="scene" pos="0 0.6 -0.46" size="0.7 0.4 0.46"/>
    <geom name="wall_front" class="scene" pos="0 0.21 0.06" size="0.7 0.01 0.06"/>
    <geom name="wall_back" class="scene" pos="0 0.99 0.06" size="0.7 0.01 0.06"/>
    <geom name="wall_left" class="scene" pos="-0.69 0.6 0.06" size="0.01 0.38 0.06"/>
    <geom name="wall_right" class="scene" pos="0.69 0.6 0.06" size="0.01 0.38 0.06"/>

    <body name="right_l0" pos="0 0 0.08">
      <inertial pos="0.024366 0.010969 0.14363" quat="0.894823 0.00899958 -0.170275 0.412573"
                mass="5.3213" diaginertia="0.0651588 0.0510944 0.0186218"/>
      <joint name="right_j0" class="arm" range="-3.0503 3.0503"/>
      <body name="head" pos="0 0 0.2965">
        <inertial pos="0.0053207 -2.6549e-05 0.1021"
                  quat="0.999993 7.08405e-05 -0.00359857 -0.000626247" mass="1.5795"
                  diaginertia="0.0118334 0.00827089 0.00496574"/>
        <body name="screen" pos="0.03 0 0.105" quat="0.5 0.5 0.5 0.5">
          <inertial pos="0 0 0" mass="0.0001" diaginertia="1e-08 1e-08 1e-08"/>
        </body>
      </body>
      <body name="right_torso_itb" pos="-0.055 0 0.22" quat="0.707107 0 -0.707107 0">
        <inertial pos="0 0 0" mass="0.0001" diaginertia="1e-08 1e-08 1e-08"/>
      </body>
      <body name="right_l1" pos="0.081 0.05 0.237" quat="0.5 -0.5 0.5 0.5">
        <inertial pos="-0.0030849 -0.026811 0.092521"
                  quat="0.424888 0.891987 0.132364 -0.0794296" mass="4.505"
                  diaginertia="0.0224339 0.0221624 0.0097097"/>
        <joint name="right_j1" class="arm" range="-3.8 -0.5"/>
        <body name="right_l2" pos="0 -0.14 0.1425" quat="0.707107 0.707107 0 0">
          <inertial pos="-0.00016044 -0.014967 0.13582"
                    quat="0.707831 -0.0524761 0.0516007 0.702537" mass="1.745"
                    diaginertia="0.0257928 0.025506 0.00292515"/>
          <joint name="right_j2" class="arm" range="-3.0426 3.0426"/>
          <body name="right_l3" pos="0 -0.042 0.26" quat="0.707107 -0.707107 0 0">
            <inertial pos="-0.0048135 -0.0281 -0.084154"
                      quat="0.902999 0.385391 -0.0880901 0.168247" mass="2.5097"
                      diaginertia="0.0102404 0.0096997 0.00369622"/>
            <joint name="right_j3" class="arm" range="-3.0439 3.0439"/>
            <body name="right_l4" pos="0 -0.125 -0.1265" quat="0.707107 0.707107 0 0">
              <inertial pos="-0.0018844 0.0069001 0.1341"
                        quat="0.803612 0.031257 -0.0298334 0.593582" mass="1.1136"
                        diaginertia="0.0136549 0.0135493 0.00127353"/>
              <joint name="right_j4" class="arm" range="-2.9761 2.9761"/>
              <body name="right_arm_itb" pos="-0.055 0 0.075" quat="0.707107 0 -0.707107 0">
                <inertial pos="0 0 0" mass="0.0001" diaginertia="1e-08 1e-08 1e-08"/>
              </body>
              <body name="right_l5" pos="0 0.031 0.275" quat="0.707107 -0.707107 0 0">
                <inertial pos="0.0061133 -0.023697 0.076416"
                          quat="0.404076 0.9135 0.0473125 0.00158335" mass="1.5625"
                          diaginertia="0.00474131 0.00422857 0.00190672"/>
                <joint name="right_j5" class="arm" range="-2.9761 2.9761"/>
                <body name="right_l6" pos="0 -0.11 0.1053"
                      quat="0.0616248 0.06163 -0.704416 0.704416">
                  <inertial pos="-8.0726e-06 0.0085838 -0.0049566"
                            quat="0.479044 0.515636 -0.513069 0.491322" mass="0.3292"
                            diaginertia="0.000360258 0.000311068 0.000214974"/>
                  <joint name="right_j6" class="arm" range="-4.7124 4.7124"/>
                  <body name="right_hand" pos="0 0 0.0245" quat="0.707107 0 0 0.707107">
                    <inertial pos="1e-08 1e-08 1e-08" quat="0.820473 0.339851 -0.17592 0.424708"
                              mass="1e-08" diaginertia="1e-08 1e-08 1e-08"/>
                    <!-- eGripperBase's convex hull as two boxes (see the header). -->
                    <geom name="gripper_base_x" class="gripper_base" pos="0.00855 0 0.0542"
                          size="0.03295 0.030 0.0267"/>
                    <geom name="gripper_base_y" class="gripper_base" pos="0.003 0 0.0542"
                          size="0.0245 0.0528 0.0267"/>
                    <!-- The hand's x axis points along right_hand's z (world down when the
                         weld holds the mocap's orientation); the fingers close along its y. -->
                    <body name="hand" pos="0 0 0.12" quat="-1 0 1 0">
                      <body name="rightclaw" pos="0 -0.05 0">
                        <geom name="rightclaw_it" class="claw"/>
                        <joint name="r_close" class="gripper" range="0 0.04"/>
                        <site name="rightEndEffector" pos="0.045 0 0" size="0.01"/>
                        <body name="rightpad" pos="0 0.003 0">
                          <geom name="rightpad_geom" class="pad"/>
                        </body>
                      </body>
                      <body name="leftclaw" pos="0 0.05 0">
                        <geom name="leftclaw_it" class="claw"/>
                        <joint name="l_close" class="gripper" range="-0.03 0"/>
                        <site name="leftEndEffector" pos="0.045 0 0" size="0.01"/>
                        <body name="leftpad" pos="0 -0.003 0">
                          <geom name="leftpad_geom" class="pad"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
              <body name="right_l4_2" pos="0 0 0">
                <inertial pos="1e-08 1e-08 1e-08" quat="0.820473 0.339851 -0.17592 0.424708"
                          mass="1e-08" diaginertia="1e-08 1e-08 1e-08"/>
              </body>
            </body>
          </body>
          <body name="right_l2_2" pos="0 0 0">
            <inertial pos="1e-08 1e-08 1e-08" quat="0.820473 0.339851 -0.17592 0.424708"
                      mass="1e-08" diaginertia="1e-08 1e-08 1e-08"/>
          </body>
        </body>
        <body name="right_l1_2" pos="0 0 0">
          <inertial pos="1e-08 1e-08 1e-08" quat="0.820473 0.339851 -0.17592 0.424708"
                    mass="1e-08" diaginertia="1e-08 1e-08 1e-08"/>
        </body>
      </body>
    </body>

    <!-- The hand's target pose, written by the task every step (position clipped to the mocap
         box, orientation fixed). -->
    <body name="mocap" mocap="true" pos="0 0 0"/>
  </worldbody>

  <equality>
    <weld name="mocap_weld" body1="mocap" body2="hand" solref="0.02 1"/>
  </equality>

  <actuator>
    <position name="r_close" class="gripper" joint="r_close"/>
    <position name="l_close" class="gripper" joint="l_close"/>
  </actuator>
</mujocoinclude>
