<!--
  DeepMind Control Suite reacher (two-link planar arm reaching a target) for pbac.
  Written for pbac from the published description of dm_control's suite reacher model
  (../shared/spec/environments.md §11.1); physically identical. Contacts are disabled, so the
  decorative ground, walls and root cylinder are left out, as are all visual-only elements.
  Bodies: world, arm, hand, finger (nbody = 4).
  Target: MuJoCo 2.2.2 (limited / ctrllimited written explicitly; autolimits is off there).
  Angles in degrees (the compiler default). Geom density is the default 1000.
  The world geom "target" is kept for reference only: its position and radius are drawn per
  episode and held in each env's own state (a shared read-only mjModel cannot hold them), so
  the task never reads geom_pos / geom_size of "target". Each env keeps its target in its own
  mjData: userdata[0..2] = target x, y, radius (nuserdata="3"; set by every reset).
  <size>: capacities only (no effect on the dynamics), far below MuJoCo 2.2.2's defaults, which
  make every mjData ~12 MB. No contacts; at most 1 constraint row (the wrist limit).
-->
<mujoco model="reacher">
  <option timestep="0.02" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <size nconmax="4" njmax="16" nstack="65536" nuserdata="3"/>

  <default>
    <joint type="hinge" axis="0 0 1" damping="0.01"/>
    <motor gear="0.05" ctrllimited="true" ctrlrange="-1 1"/>
  </default>

  <worldbody>
    <body name="arm" pos="0 0 0.01">
      <joint name="shoulder" limited="false"/>
      <geom name="arm" type="capsule" fromto="0 0 0 0.12 0 0" size="0.01"/>
      <body name="hand" pos="0.12 0 0">
        <joint name="wrist" limited="true" range="-160 160"/>
        <geom name="hand" type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
        <body name="finger" pos="0.12 0 0">
          <geom name="finger" type="sphere" size="0.01"/>
        </body>
      </body>
    </body>
    <geom name="target" type="sphere" pos="0 0 0.01" size="0.05"/>
  </worldbody>

  <actuator>
    <motor name="shoulder" joint="shoulder"/>
    <motor name="wrist" joint="wrist"/>
  </actuator>
</mujoco>
