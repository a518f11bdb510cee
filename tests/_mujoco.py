"""MuJoCo as the reference for MJCF files: its body poses and equality rows, in Pinocchio's q."""

from __future__ import annotations

import mujoco
import numpy as np


def load(path, contacts=False):
    """(MjModel, MjData) of a file, contacts disabled (only the equality rows in efc_*)."""
    m = mujoco.MjModel.from_xml_path(str(path))
    if not contacts:
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    m.opt.jacobian = int(mujoco.mjtJacobian.mjJAC_DENSE)
    return m, mujoco.MjData(m)


def to_pin(m, qpos):
    """MuJoCo qpos (nq,) -> Pinocchio q: quaternions [w x y z] -> [x y z w], joints in file order."""
    out = []
    for j in range(m.njnt):
        a = m.jnt_qposadr[j]
        t = m.jnt_type[j]
        if t == mujoco.mjtJoint.mjJNT_FREE:
            out += list(qpos[a:a + 3]) + list(qpos[a + 4:a + 7]) + [qpos[a + 3]]
        elif t == mujoco.mjtJoint.mjJNT_BALL:
            out += list(qpos[a + 1:a + 4]) + [qpos[a]]
        else:
            out.append(qpos[a])
    return np.array(out)


def random_qpos(m, rng, scale=0.3):
    """A random MuJoCo configuration near qpos0 (unit quaternions)."""
    q = np.array(m.qpos0, dtype=float)
    dq = rng.normal(scale=scale, size=m.nv)
    mujoco.mj_integratePos(m, q, dq, 1.0)
    return q


def forward(m, d, qpos):
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)


def body_poses(m, d):
    """{body name: (position (3,), rotation (3, 3))} in the world."""
    out = {}
    for b in range(1, m.nbody):
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, d.xquat[b])
        out[m.body(b).name] = (np.array(d.xpos[b]), R.reshape(3, 3))
    return out


def equality_rows(m, d):
    """{equality name: (efc_pos (k,), efc_J (k, nv))} of the active equality rows."""
    out = {}
    J = np.array(d.efc_J).reshape(d.nefc, m.nv)
    for i in range(d.nefc):
        if d.efc_type[i] != mujoco.mjtConstraint.mjCNSTR_EQUALITY:
            continue
        name = m.eq(d.efc_id[i]).name
        pos, rows = out.setdefault(name, ([], []))
        pos.append(d.efc_pos[i])
        rows.append(J[i])
    return {k: (np.array(p), np.array(r)) for k, (p, r) in out.items()}


def velocity_map(m, robot, q):
    """(nv_mj, nv_pin) matrix T with v_mj = T v_pin at Pinocchio's q (free joints: MuJoCo's
    linear velocity is in the world frame, Pinocchio's in the body frame)."""
    import pinocchio as pin

    T = np.eye(m.nv)
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            a = m.jnt_dofadr[j]
            iq = robot.model.joints[j + 1].idx_q
            R = pin.Quaternion(np.array(q[iq + 3:iq + 7])).toRotationMatrix()
            T[a:a + 3, a:a + 3] = R
    return T


# a free root with pos and quat; hinges with ref values and joint pos offsets; a ball joint
# off its body frame; a connect whose body1 has a joint offset; a keyframe
FLOATING = """<mujoco model="floating">
  <worldbody>
    <body name="pelvis" pos="0.1 0.2 1.0" quat="0.9 0.1 0.3 0.2">
      <freejoint/>
      <geom type="sphere" size="0.05"/>
      <body name="thigh" pos="0.05 0 -0.1" quat="0.8 0.3 0.1 0.4">
        <joint name="hip" type="hinge" axis="0 1 0" pos="0.02 0.01 0.03" ref="17"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.02"/>
        <body name="rod" pos="-0.05 0 -0.2">
          <joint type="ball" pos="0 0.01 0.15"/>
          <geom type="capsule" fromto="0 0 0.15 0 0 -0.2" size="0.005"/>
        </body>
        <body name="shin" pos="0 0 -0.4">
          <joint name="knee" type="hinge" axis="0 1 0.2" pos="0.0 0.02 0.05" ref="-45"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="c1" body1="rod" body2="shin" anchor="0.01 0.02 -0.2"/>
    <connect name="c2" body1="shin" body2="pelvis" anchor="0.01 0.02 0.03"/>
    <weld name="w1" body1="rod" body2="thigh"/>
  </equality>
  <keyframe>
    <key name="home" qpos="0 0 0.9 1 0 0 0 0.4 0.9 0.1 0.1 0.3 -0.5"/>
  </keyframe>
</mujoco>
"""
