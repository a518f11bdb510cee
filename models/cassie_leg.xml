<mujoco model="cassie_leg">
  <!-- A Cassie-like left leg under one fixed root body (the pelvis, 1.15 m up, no joint):
       hip roll, hip pitch (thigh), knee, knee spring (shin), tarsus, toe, and two rods.
       The achilles rod hangs from the thigh by a ball joint (placed off the rod's body
       frame: joint pos) and is closed to the heel of the tarsus by a <connect>: the rod can
       spin about its own axis (a free motion). The knee spring is locked by a <weld>. The
       plantar rod (hinge on the foot crank) reaches the toe: its pin to the toe is a hinge
       closure, which MJCF cannot express (a connect is a ball); examples/closed_chain_leg.py
       closes it with robot.add_loop("revolute", ...). Motors (Cassie's): hip_roll,
       hip_pitch, knee, toe_motor. The pose written is the assembled one; the hinge ref
       values label it (knee -45 deg, tarsus 58 deg, ...: qpos0 = ref). Lengths in [m]. -->
  <compiler angle="degree"/>
  <default>
    <geom rgba="0.6 0.6 0.7 1" density="500" contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.9 0.9 0.9 1"/>
    <body name="pelvis" pos="0 0 1.15">
      <geom type="box" size="0.06 0.12 0.04" pos="0 0 0.05"/>
      <body name="hip_roll" pos="0 0.09 0">
        <joint name="hip_roll" type="hinge" axis="1 0 0" range="-15 15" ref="0"/>
        <geom type="cylinder" fromto="-0.04 0 0 0.04 0 0" size="0.03"/>
        <body name="thigh" pos="0 0 -0.06">
          <joint name="hip_pitch" type="hinge" axis="0 1 0" range="-50 80" ref="10"/>
          <geom type="capsule" fromto="0 0 0 0.05 0 -0.35" size="0.025"/>
          <body name="achilles_rod" pos="-0.07 0 -0.36">
            <joint name="achilles_rod" type="ball" pos="0.02 0 0.33"/>
            <geom type="capsule" fromto="0.02 0 0.33 -0.02 0 -0.33" size="0.006" rgba="0.8 0.3 0.2 1"/>
          </body>
          <body name="knee" pos="0.05 0 -0.35">
            <joint name="knee" type="hinge" axis="0 1 0" range="-120 -20" ref="-45"/>
            <geom type="sphere" size="0.03"/>
            <body name="shin" pos="0 0 0">
              <joint name="knee_spring" type="hinge" axis="0 1 0" pos="0.01 0 -0.02" ref="0"/>
              <geom type="capsule" fromto="0 0 0 -0.08 0 -0.37" size="0.02"/>
              <body name="tarsus" pos="-0.08 0 -0.37">
                <joint name="tarsus" type="hinge" axis="0 1 0" range="30 150" ref="58"/>
                <geom type="capsule" fromto="0 0 0 0.1 0 -0.36" size="0.018"/>
                <geom type="sphere" size="0.012" pos="-0.06 0 0.03"/>
                <body name="foot_crank" pos="0.03 0 -0.05">
                  <joint name="toe_motor" type="hinge" axis="0 1 0" range="-60 60" ref="0"/>
                  <geom type="capsule" fromto="0 0 0 -0.045 0 -0.01" size="0.008"/>
                  <body name="plantar_rod" pos="-0.045 0 -0.01">
                    <joint name="plantar" type="hinge" axis="0 1 0" ref="0"/>
                    <geom type="capsule" fromto="0 0 0 0.065 0 -0.285" size="0.005" rgba="0.8 0.3 0.2 1"/>
                  </body>
                </body>
                <body name="toe" pos="0.1 0 -0.36">
                  <joint name="toe" type="hinge" axis="0 1 0" range="-90 30" ref="-60"/>
                  <geom type="box" size="0.09 0.025 0.01" pos="0.02 0 -0.01"/>
                  <site name="toe_tip" pos="0.11 0 -0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="achilles" body1="achilles_rod" body2="tarsus" anchor="-0.02 0 -0.33"/>
    <weld name="knee_spring_lock" body1="knee" body2="shin"/>
  </equality>
  <keyframe>
    <key name="home" qpos="0 0.174533 1 0 0 0 -0.785398 0 1.012291 0 0 -1.047198"/>
  </keyframe>
</mujoco>
