<mujoco model="slider_crank">
  <!-- The offset slider-crank of slider_crank.toml as MJCF: crank and rod hinges, a slide
       joint for the piston, closed by a <connect> at the piston pin. At qpos = 0 the crank
       is at 30 deg. 3 x 5 + 3 = 18 joint rows of rank 17; drive the joint "crank". -->
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom type="box" size="0.15 0.005 0.005" pos="0.15 0.01 -0.02"/>
      <body name="crank" pos="0 0 0" quat="0.9659258262890682 0 0 0.25881904510252068">
        <joint name="crank" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.05 0 0" size="0.005"/>
        <body name="rod" pos="0.05 0 0" quat="0.95553290693486692 0 0 -0.29488449224162855">
          <joint name="rod" type="hinge" axis="0 0 1"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.005"/>
        </body>
      </body>
      <body name="slider" pos="0.24273797694101326 0.01 0">
        <joint name="slider" type="slide" axis="1 0 0"/>
        <geom type="box" size="0.02 0.01 0.01"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="C" body1="rod" body2="slider" anchor="0.2 0 0"/>
  </equality>
</mujoco>
