"""What the viewer reads of a mechanism: body names, joints and their attachment points."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def _joint_point(joint, side):
    """Body-frame attachment point of a joint: its public `point_i` / `point_j` (3,) [m]."""
    point = getattr(joint, f"point_{side}", None)
    if point is None:
        raise InputError(f"mechanism: joint {getattr(joint, 'name', joint)!r} has no point_{side}")
    return point


class _MechanismLayout:
    """What the viewer reads of a Mechanism: body names, joints and their points."""

    def __init__(self, mechanism):
        names = getattr(mechanism, "body_names", None)
        if names is None:
            bodies = getattr(mechanism, "bodies", None)
            if bodies is None:
                raise InputError("mechanism: expected an object with .body_names and .joints")
            names = [getattr(b, "name", b) for b in bodies]
        self.body_names = [str(n) for n in names]
        index = {n: b for b, n in enumerate(self.body_names)}
        joints = getattr(mechanism, "joints", None)
        if joints is None:
            raise InputError("mechanism: expected an object with .joints")
        if isinstance(joints, dict):
            joints = joints.values()

        def body_index(b):
            if isinstance(b, str):
                return -1 if b == "ground" else index[b]
            return int(b)

        self.joints = []
        self.body_points = [[] for _ in self.body_names]
        for k, j in enumerate(joints):
            name = str(getattr(j, "name", None) or f"joint{k}")
            kind = str(getattr(j, "kind", type(j).__name__)).lower()
            bi, bj = body_index(j.body_i), body_index(j.body_j)
            si = np.asarray(_joint_point(j, "i"), dtype=float).reshape(3)
            sj = np.asarray(_joint_point(j, "j"), dtype=float).reshape(3)
            self.joints.append((name, kind, bi, bj, si, sj))
            for b, s in ((bi, si), (bj, sj)):
                if b >= 0 and not any(np.allclose(s, p) for p in self.body_points[b]):
                    self.body_points[b].append(s)

    def check_q(self, q, batch=False):
        n = 7 * len(self.body_names)
        q = np.asarray(q, dtype=float)
        if q.ndim != (2 if batch else 1) or q.shape[-1] != n:
            expected = f"(T, {n})" if batch else f"({n},)"
            raise InputError(f"q: expected shape {expected} (7 per body), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("q: expected finite values")
        return q

    def poses(self, q):
        """Positions (..., nb, 3) and rotations (..., nb, 3, 3) from q (..., 7 nb)."""
        from ..rotation import _ep_to_rotation

        qb = q.reshape(*q.shape[:-1], len(self.body_names), 7)
        ep = qb[..., 3:] / np.linalg.norm(qb[..., 3:], axis=-1, keepdims=True)
        return qb[..., :3], _ep_to_rotation(ep)

    def marker_positions(self, r, A):
        """(joint name, side, world position (..., 3)) of every joint marker."""
        out = []
        for name, _kind, bi, bj, si, sj in self.joints:
            for side, b, s in (("i", bi, si), ("j", bj, sj)):
                if b < 0:
                    pos = np.broadcast_to(s, r.shape[:-2] + (3,))
                else:
                    pos = r[..., b, :] + np.einsum("...ij,j->...i", A[..., b, :, :], s)
                out.append((name, side, np.asarray(pos)))
        return out
