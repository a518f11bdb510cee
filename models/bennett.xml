<mujoco model="bennett">
  <!-- The Bennett linkage of bennett.toml as MJCF: a chain of three hinges under one fixed
       wrapper body; the fourth revolute (link3 to the ground) is closed by two <connect>
       (ball) constraints at two points of its axis, 0.1 m apart. At qpos = 0 joint 1 is
       at 60 deg. 3 x 5 + 2 x 3 = 21 joint rows of rank 17; drive the joint "link1". -->
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom type="sphere" size="0.01"/>
      <body name="link1" pos="0 0 0" quat="0.86602540378443871 0 0 0.5">
        <joint name="link1" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.006"/>
        <body name="link2" pos="0.2 0 0" quat="0.19971343001756459 0.053513052290855956 -0.25322648230842049 0.9450540977969667">
          <joint name="link2" type="hinge" axis="0 0 1"/>
          <geom type="capsule" fromto="0 0 0 0.34641016151377552 0 0" size="0.006"/>
          <body name="link3" pos="0.34641016151377552 0 0" quat="0.75 0.4330127018922193 0.24999999999999992 -0.4330127018922193">
            <joint name="link3" type="hinge" axis="0 0 1"/>
            <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.006"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="J4a" body1="link3" body2="base" anchor="0.2 0 0"/>
    <connect name="J4b" body1="link3" body2="base" anchor="0.20000000000000001 -0.049999999999999996 0.086602540378443879"/>
  </equality>
</mujoco>
