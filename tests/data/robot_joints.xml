<mujoco model="mbkin_joints">
  <!-- a small tree exercising every MJCF joint type for tests/test_robot.py -->
  <worldbody>
    <body name="base" pos="0.1 0 0.5">
      <joint name="hinge_unaligned" type="hinge" axis="0.3 -0.5 0.8"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1"/>
      <body name="slider" pos="0.2 0.1 0" euler="0.3 0.2 0.1">
        <joint name="slide_x" type="slide" axis="1 0 0"/>
        <geom type="sphere" size="0.03" mass="1"/>
        <body name="ball_body" pos="0 0.3 0.1">
          <joint name="ball" type="ball"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.02" mass="1"/>
          <body name="floating" pos="0.1 0 0.3" quat="0.9 0.1 0.3 0.2">
            <freejoint name="free_mid"/>
            <geom type="box" size="0.02 0.03 0.04" mass="1"/>
            <body name="tip" pos="0 0.2 0">
              <joint name="hinge_z" type="hinge" axis="0 0 1"/>
              <geom type="sphere" size="0.02" mass="1"/>
            </body>
          </body>
        </body>
      </body>
      <body name="arm2" pos="-0.2 0 0">
        <joint name="hinge_y" type="hinge" axis="0 1 0"/>
        <geom type="sphere" size="0.02" mass="1"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="tie" body1="tip" body2="arm2" anchor="0 0.1 0"/>
  </equality>
</mujoco>
