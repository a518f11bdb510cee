r"""``pinocchio.integrate`` over a batch of configurations, joint type by joint type.

:class:`Integrator` applies :math:`q \oplus \delta` to (N, nq) configurations and (N, nv)
steps at once for the usual joint types (revolute, prismatic, continuous, spherical,
free-flyer, translation; others go through ``pin.integrate`` sample by sample), with
Pinocchio's exponential maps: a ball joint :math:`Q \exp(\delta)` (quaternion
product), a free-flyer :math:`M \exp_{SE(3)}(\delta)` (body-frame twist, linear first).
Tested against ``pin.integrate`` (tests/test_closure.py).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Integrator"]


def _quat_mul(a, b):
    # [x, y, z, w] products, (..., 4)
    av, aw, bv, bw = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv),
                           aw * bw - np.sum(av * bv, axis=-1, keepdims=True)], axis=-1)


def _exp_quat(w):
    # rotation vector (..., 3) -> unit quaternion [x, y, z, w]
    th = np.linalg.norm(w, axis=-1, keepdims=True)
    half = 0.5 * th
    small = th < 1e-8
    s = np.where(small, 0.5 - th * th / 48.0, np.sin(half) / np.where(small, 1.0, th))
    return np.concatenate([s * w, np.cos(half)], axis=-1)


def _quat_rotate(q, v):
    # rotate v (..., 3) by unit quaternion q [x, y, z, w]
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _se3_translation(w, v):
    # V(w) v of SE(3)'s exponential: v + (1 - cos t)/t^2 w x v + (t - sin t)/t^3 w x (w x v)
    th2 = np.sum(w * w, axis=-1, keepdims=True)
    th = np.sqrt(th2)
    small = th < 1e-4
    ts = np.where(small, 1.0, th)
    c1 = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0, (1.0 - np.cos(ts)) / (ts * ts))
    c2 = np.where(small, 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0,
                  (ts - np.sin(ts)) / (ts * ts * ts))
    wv = np.cross(w, v)
    return v + c1 * wv + c2 * np.cross(w, wv)


class Integrator:
    """``pin.integrate`` over a batch (N, nq) x (N, nv), joint by joint (vectorised)."""

    _VECTOR = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
               "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
               "JointModelTranslation"}

    def __init__(self, model):
        self.model = model
        self.parts = []
        self.general = False
        for i in range(1, model.njoints):
            jm = model.joints[i]
            kind = jm.shortname()
            iq, iv = jm.idx_q, jm.idx_v
            if kind in self._VECTOR:
                self.parts.append(("vec", iq, iv, jm.nq))
            elif kind == "JointModelSpherical":
                self.parts.append(("so3", iq, iv, 4))
            elif kind == "JointModelFreeFlyer":
                self.parts.append(("se3", iq, iv, 7))
            elif kind in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
                          "JointModelRevoluteUnboundedUnaligned"):
                self.parts.append(("so2", iq, iv, 2))
            else:
                self.general = True

    def __call__(self, q, dv):
        if self.general:
            import pinocchio as pin

            return np.array([pin.integrate(self.model, a, b) for a, b in zip(q, dv)])
        out = q.copy()
        for kind, iq, iv, n in self.parts:
            if kind == "vec":
                out[:, iq:iq + n] += dv[:, iv:iv + n]
            elif kind == "so3":
                out[:, iq:iq + 4] = _quat_mul(q[:, iq:iq + 4], _exp_quat(dv[:, iv:iv + 3]))
            elif kind == "so2":
                c, s = q[:, iq], q[:, iq + 1]
                cd, sd = np.cos(dv[:, iv]), np.sin(dv[:, iv])
                out[:, iq], out[:, iq + 1] = c * cd - s * sd, s * cd + c * sd
            else:
                quat = q[:, iq + 3:iq + 7]
                w = dv[:, iv + 3:iv + 6]
                out[:, iq:iq + 3] += _quat_rotate(quat, _se3_translation(w, dv[:, iv:iv + 3]))
                out[:, iq + 3:iq + 7] = _quat_mul(quat, _exp_quat(w))
        return out
