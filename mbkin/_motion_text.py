"""Readable text of a motion direction of a constrained system, body by body (for :mod:`._mobility`).

A direction x of the coordinates is told for each moving body as a rotation about an
axis (world components, and body-frame components in brackets) through a point, a
translation along a direction, or a screw with its pitch; "its own axis, the line through
S1 and S2" when two distinct joint points of the body lie on the rotation axis. Imports
numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["describe"]

SHOWN_BODIES = 3


def _vec(u):
    return "(" + ", ".join(f"{c:.3g}" if abs(c) >= 5e-4 else "0" for c in u) + ")"


def _unit(u):
    k = int(np.argmax(np.abs(u)))
    return u / np.linalg.norm(u) * (1.0 if u[k] >= 0 else -1.0)


def _describe_body(v, w, R, r, L, points):
    """Text of one body's motion: linear velocity v of its origin, angular velocity w (world)."""
    nw = float(np.linalg.norm(w))
    nv = float(np.linalg.norm(v))
    if nw * L > 1e-9 * (nv + nw * L):
        u = _unit(w)
        p = r + np.cross(w, v) / nw ** 2                # the axis' point nearest the origin
        pitch = float(w @ v) / nw ** 2
        on = [(name, s) for name, s in points if np.linalg.norm(np.cross(s - p, u)) <= 1e-6 * L]
        through = [name for name, _ in on]
        distinct = [s for k, (_, s) in enumerate(on)
                    if all(np.linalg.norm(s - s2) > 1e-6 * L for _, s2 in on[:k])]
        local = _unit(R.T @ u)
        if len(distinct) >= 2:
            where = f"its own axis {_vec(u)} [body {_vec(local)}], the line through " \
                    f"{' and '.join(through[:2])}"
        else:
            where = f"{_vec(u)} [body {_vec(local)}] through {_vec(p)} m" + (
                f" (joint {through[0]})" if through else "")
        if abs(pitch) <= 1e-6 * L:
            return f"rotation about {where}"
        return f"screw about {where}, pitch {pitch:.3g} m/rad"
    if nv == 0.0:
        return "still"
    u = _unit(v)
    return f"translation along {_vec(u)} [body {_vec(_unit(R.T @ u))}]"


def describe(system, x, bodies, q, L, points):
    """Text of a motion direction x (n,)."""
    if bodies is None:
        labels = (list(system.obj.velocity_names()) if hasattr(system.obj, "velocity_names")
                  else [f"v[{i}]" for i in range(x.size)])
        xs = x / np.abs(x).max()
        big = np.flatnonzero(np.abs(xs) > 1e-6)
        big = big[np.argsort(-np.abs(xs[big]))]
        text = ", ".join(f"{labels[i]} {xs[i]:+.3g}" for i in big[:6])
        return text + (f", ... ({big.size - 6} more)" if big.size > 6 else "")
    names, R, r = bodies
    v, w = system.twists(x, R)
    mag = np.linalg.norm(v, axis=1) + L * np.linalg.norm(w, axis=1)
    top = float(mag.max()) if mag.size else 0.0
    if top == 0.0:
        return "no body moves"
    v, w, mag = v / top, w / top, mag / top
    moving = np.flatnonzero(mag > 1e-6)
    moving = moving[np.argsort(-mag[moving], kind="stable")]
    parts = [f"{names[b]}: {_describe_body(v[b], w[b], R[b], r[b], L, points.get(names[b], []))}"
             for b in moving[:SHOWN_BODIES]]
    if moving.size == 1:
        return parts[0]
    more = moving.size - SHOWN_BODIES
    return (f"{moving.size} bodies move together: " + "; ".join(parts)
            + (f"; and {more} more" if more > 0 else ""))
