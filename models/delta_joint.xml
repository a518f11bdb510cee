<mujoco model="delta_joint">
  <!-- A delta robot in joint coordinates, under one fixed root body (the base, 1 m up, no
       joint): three arms on hinges (shoulder1..3, the motors) 120 deg apart, each carrying a
       parallelogram of two rods on ball joints; the platform hangs from rod1a by a ball joint
       and the five other rods are closed to it by <connect> equalities. 15 loop rows on 21
       passive coordinates: 3 degrees of freedom (the platform translates), and each rod can
       spin about its own axis (6 free motions, given no motion by robot.closure). The pose
       written is the assembled one (arms 30 deg below the horizontal). Lengths in [m]:
       base radius 0.2, arm 0.25, rod 0.5, platform radius 0.05, rod spacing 0.08. -->
  <default>
    <geom rgba="0.6 0.6 0.7 1" density="500" contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 1">
      <geom type="cylinder" fromto="0 0 0 0 0 0.02" size="0.23"/>
      <body name="arm1" pos="0.2 0 0">
        <joint name="shoulder1" type="hinge" axis="-0 1 0" range="-60 60"/>
        <geom type="capsule" fromto="0 0 0 0.216506350946 0 -0.125" size="0.012"/>
        <geom type="capsule" fromto="0.216506350946 -0.04 -0.125 0.216506350946 0.04 -0.125" size="0.008"/>
            <body name="rod1a" pos="0.216506350946 0.04 -0.125">
              <joint name="rod1a" type="ball"/>
              <geom type="capsule" fromto="0 0 0 -0.366506350946 0 -0.340107475243" size="0.005" rgba="0.8 0.3 0.2 1"/>
              <body name="platform" pos="-0.366506350946 0 -0.340107475243">
                <joint name="platform" type="ball"/>
                <geom type="cylinder" fromto="-0.05 -0.04 0 -0.05 -0.04 -0.01" size="0.065" rgba="0.3 0.5 0.8 1"/>
                <geom type="sphere" size="0.008" pos="1.38777878078e-17 0 0"/>
                <geom type="sphere" size="0.008" pos="1.38777878078e-17 -0.08 0"/>
                <geom type="sphere" size="0.008" pos="-0.109641016151 -0.0166987298108 0"/>
                <geom type="sphere" size="0.008" pos="-0.0403589838486 0.0233012701892 0"/>
                <geom type="sphere" size="0.008" pos="-0.0403589838486 -0.103301270189 0"/>
                <geom type="sphere" size="0.008" pos="-0.109641016151 -0.0633012701892 0"/>
                <site name="tool" pos="-0.05 -0.04 -0.05"/>
              </body>
            </body>
            <body name="rod1b" pos="0.216506350946 -0.04 -0.125">
              <joint name="rod1b" type="ball"/>
              <geom type="capsule" fromto="0 0 0 -0.366506350946 0 -0.340107475243" size="0.005" rgba="0.8 0.3 0.2 1"/>
            </body>
      </body>
      <body name="arm2" pos="-0.1 0.173205080757 0">
        <joint name="shoulder2" type="hinge" axis="-0.866025403784 -0.5 0" range="-60 60"/>
        <geom type="capsule" fromto="0 0 0 -0.108253175473 0.1875 -0.125" size="0.012"/>
        <geom type="capsule" fromto="-0.0736121593217 0.2075 -0.125 -0.142894191624 0.1675 -0.125" size="0.008"/>
            <body name="rod2a" pos="-0.142894191624 0.1675 -0.125">
              <joint name="rod2a" type="ball"/>
              <geom type="capsule" fromto="0 0 0 0.183253175473 -0.317403810568 -0.340107475243" size="0.005" rgba="0.8 0.3 0.2 1"/>
            </body>
            <body name="rod2b" pos="-0.0736121593217 0.2075 -0.125">
              <joint name="rod2b" type="ball"/>
              <geom type="capsule" fromto="0 0 0 0.183253175473 -0.317403810568 -0.340107475243" size="0.005" rgba="0.8 0.3 0.2 1"/>
            </body>
      </body>
      <body name="arm3" pos="-0.1 -0.173205080757 0">
        <joint name="shoulder3" type="hinge" axis="0.866025403784 -0.5 0" range="-60 60"/>
        <geom type="capsule" fromto="0 0 0 -0.108253175473 -0.1875 -0.125" size="0.012"/>
        <geom type="capsule" fromto="-0.142894191624 -0.1675 -0.125 -0.0736121593217 -0.2075 -0.125" size="0.008"/>
            <body name="rod3a" pos="-0.0736121593217 -0.2075 -0.125">
              <joint name="rod3a" type="ball"/>
              <geom type="capsule" fromto="0 0 0 0.183253175473 0.317403810568 -0.340107475243" size="0.005" rgba="0.8 0.3 0.2 1"/>
            </body>
            <body name="rod3b" pos="-0.142894191624 -0.1675 -0.125">
              <joint name="rod3b" type="ball"/>
              <geom type="capsule" fromto="0 0 0 0.183253175473 0.317403810568 -0.340107475243" size="0.005" rgba="0.8 0.3 0.2 1"/>
            </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="ball1b" body1="rod1b" body2="platform" anchor="-0.366506350946 0 -0.340107475243"/>
    <connect name="ball2a" body1="rod2a" body2="platform" anchor="0.183253175473 -0.317403810568 -0.340107475243"/>
    <connect name="ball2b" body1="rod2b" body2="platform" anchor="0.183253175473 -0.317403810568 -0.340107475243"/>
    <connect name="ball3a" body1="rod3a" body2="platform" anchor="0.183253175473 0.317403810568 -0.340107475243"/>
    <connect name="ball3b" body1="rod3b" body2="platform" anchor="0.183253175473 0.317403810568 -0.340107475243"/>
  </equality>
</mujoco>
