<mujoco model="loop_fourbar">
  <!-- A spatial four-bar: two hinged chains under one fixed wrapper body, closed by a
       <connect> (ball) between the coupler tip and the rocker tip, and a small arm welded
       to the rocker. Lengths in [m]. -->
  <worldbody>
    <body name="base" pos="0 0 0.5">
      <geom type="box" size="0.3 0.02 0.02"/>
      <body name="crank" pos="-0.2 0 0">
        <joint name="j_crank" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.01"/>
        <body name="coupler" pos="0 0 0.1" quat="0.9238795 0 0.3826834 0">
          <joint name="j_coupler" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.01"/>
        </body>
      </body>
      <body name="rocker" pos="0.2 0 0">
        <joint name="j_rocker" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.01"/>
        <body name="arm" pos="0 0 0.3">
          <joint name="j_arm" type="ball"/>
          <geom type="sphere" size="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="loop" body1="coupler" body2="rocker" anchor="0 0 0.4"/>
    <weld body1="arm" body2="rocker"/>
  </equality>
</mujoco>
