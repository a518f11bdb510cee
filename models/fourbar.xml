<mujoco model="fourbar">
  <!-- The planar crank-rocker four-bar of fourbar.toml as MJCF: a tree of hinges under one
       fixed wrapper body, closed by a <connect> (ball joint) at the coupler-rocker pin.
       Joint and body names match the .toml bodies; lengths in [m]. At qpos = 0 the linkage
       is closed with the crank at 30 deg. Spatially: 3 x 5 + 3 = 18 joint rows of rank 17
       (one redundant), 1 degree of freedom; drive the joint "crank" to analyse it. -->
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom type="box" size="0.16 0.01 0.005" pos="0.15 0 -0.02"/>
      <body name="crank" pos="0 0 0" quat="0.9659258262890682 0 0 0.25881904510252068">
        <joint name="crank" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.006"/>
        <body name="coupler" pos="0.1 0 0" quat="0.99984004695753814 0 0 0.017885203380107649">
          <joint name="coupler" type="hinge" axis="0 0 1"/>
          <geom type="capsule" fromto="0 0 0 0.35 0 0" size="0.006"/>
        </body>
      </body>
      <body name="rocker" pos="0.3 0 0" quat="0.816405162342831 0 0 0.57747953288404574">
        <joint name="rocker" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.006"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="C" body1="coupler" body2="rocker" anchor="0.35 0 0"/>
  </equality>
</mujoco>
