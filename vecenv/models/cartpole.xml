<!--
  DeepMind Control Suite cartpole (one pole on a cart sliding along x) for pbac.
  Written for pbac from the published description of dm_control's suite cartpole model
  (google-deepmind/dm_control, dm_control/suite/cartpole.xml); physically identical.
  Contacts are disabled, so the decorative floor and rails are left out, as are all
  visual-only elements. Bodies: world, cart, pole_1 (nbody = 3).
  Target: MuJoCo 2.2.2 (limited / ctrllimited written explicitly; autolimits is off there).
  Hinge angle 0 = pole pointing up.
  <size>: capacities only (no effect on the dynamics), far below MuJoCo 2.2.2's defaults, which
  make every mjData ~12 MB. No contacts; at most 1 constraint row (the slider limit).
-->
<mujoco model="cartpole">
  <option timestep="0.01" integrator="RK4">
    <flag contact="disable"/>
  </option>
  <size nconmax="4" njmax="16" nstack="65536"/>

  <worldbody>
    <body name="cart" pos="0 0 1">
      <joint name="slider" type="slide" axis="1 0 0" limited="true" range="-1.8 1.8"
             solreflimit="0.08 1" damping="5e-4"/>
      <geom name="cart" type="box" size="0.2 0.15 0.1" mass="1"/>

      <body name="pole_1">
        <joint name="hinge_1" type="hinge" axis="0 1 0" damping="2e-6"/>
        <geom name="pole_1" type="capsule" fromto="0 0 0 0 0 1" size="0.045" mass="0.1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="slide" joint="slider" gear="10" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
