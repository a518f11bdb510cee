r"""Compiled twin of :func:`mbkin.robot.tree.forward` (private; needs numba).

The numpy code of :mod:`mbkin.robot.tree` is the source of truth; this module
computes the same recursion on blocks of ``LANES`` samples laid out as a
structure of arrays (the samples last, see the comment above ``LANES``): each
piece of a step is one loop over the samples of the block, which LLVM turns into
vector code, and each sample's outputs are written once, contiguously, at the end
of its block. Two departures from the numpy code, equal to rounding: sin and
cos of revolute joints are evaluated by a vectorised polynomial (within 2 ulp of
libm, :func:`_sincos`), and a screw's translation d = k_v θ u is differentiated
by the product rule from the axis' levels rather than by its own Leibniz sums.
It reads the steps as packed by :func:`mbkin.robot.tree.pack` (columns in
:mod:`.tree_layout`) and shares its binomial table and quaternion rotation with
the constraint kernels (:mod:`.common`). The Pinocchio comparisons of
``tests/test_robot.py`` run on both (the ``kernel`` fixture of
``tests/conftest.py``), and ``tests/test_tree_numba.py`` compares the two on every
joint type and order (to 1e-14 of each array's largest entry).

Importing this module raises ImportError when numba is missing; the choice is
made by :func:`mbkin._kernels.compiled` only.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
from numba import njit

from .._validate import EP_TOLERANCE, MOTION_INPUT_MAX
from . import pool as _pool
from .common import BINOM, quat_rotation
from .tree_layout import (
    CO,
    CVR,
    CWR,
    DR,
    FR,
    HAS_D,
    HAS_ROT,
    IQ,
    IV,
    KIND,
    KV,
    KW,
    LANES,
    LIN,
    NL,
    NSCR,
    OMG,
    OUT,
    PARENT,
    POS,
    QROT,
    ROT,
    ROTMODE,
    RQ,
    SI,
    SLOT,
    SMALL,
    TH,
    TMODE,
    TT,
    TV0,
    TW0,
    UNBOUNDED,
)
from .tree_point import point_kernel

# numba's option _nrt=False (no reference counting: for the helpers, which take arrays and
# never make them; their calls then cost nothing) is not in its typing stubs
_njit: Any = njit

# flag a norm block for the caller's exact check a little before the tolerance (the two
# sums may round differently)
NORM_FLAG = EP_TOLERANCE * (1.0 - 1e-9)
FMAX = MOTION_INPUT_MAX  # inputs beyond (finite or not) are flagged: their products overflow


# --- the engine ---------------------------------------------------------------------------------
# A block of LANES samples goes through the tree together, one sample per lane: every
# array below has the lanes last, and each piece of a step is one loop over the lanes
# whose body is the whole piece, which LLVM turns into vector code (4 lanes a vector, one
# vector a loop iteration). A partial last block is padded with copies of its last sample:
# every lane loop runs LANES (16) times, or SMALL (4) for a block of at most 4 samples (a
# call on a few samples), always whole vectors, so that each sample goes through the same
# instructions wherever it sits and the bits do not depend on the split or the batch length
# (tests/test_threads.py, test_tree_numba.py).
#
#   Sl (nslots, SLOT, LANES)  frame slots (0 the world, 1..nb the bodies, then the
#                             intermediate frames): r, A row-major, ω^(0..3), r^(1..4)
#   W  (NSCR, LANES)          the step being computed (rows in tree_layout)
#   V  (nvr, 4, LANES)        v and its derivatives, row by row (levels above n are 0)
#   Q  (nq, LANES)            q
#
# The lane loops index each array with one runtime index (a slot, a v row) and constant
# offsets after it, and test at entry that the shapes are the constants they are: LLVM
# then sees that the rows of one frame lie at constant distances, needs only a few
# run-time overlap checks, and vectorises. Constants of the step are copied to locals
# first (a load from another array inside the loop would need a check of its own).
# Frames are read and written through two views of the one slot array (Sl, Cs): LLVM
# cannot tell two slots of one array apart, but checks two arrays for overlap at run time.


@_njit(_nrt=False)
def _consts(cst, st):  # pragma: no cover - compiled
    # the first 33 constants of step st as locals
    return (cst[st, 0], cst[st, 1], cst[st, 2], cst[st, 3], cst[st, 4], cst[st, 5],
            cst[st, 6], cst[st, 7], cst[st, 8], cst[st, 9], cst[st, 10], cst[st, 11],
            cst[st, 12], cst[st, 13], cst[st, 14], cst[st, 15], cst[st, 16], cst[st, 17],
            cst[st, 18], cst[st, 19], cst[st, 20], cst[st, 21], cst[st, 22], cst[st, 23],
            cst[st, 24], cst[st, 25], cst[st, 26], cst[st, 27], cst[st, 28], cst[st, 29],
            cst[st, 30], cst[st, 31], cst[st, 32])


@_njit(fastmath={"contract"}, _nrt=False)
def _cross(a0, a1, a2, b0, b1, b2):  # pragma: no cover - compiled
    # a x b: the first term of a Leibniz sum (C(k, 0) = 1)
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@_njit(fastmath={"contract"}, _nrt=False)
def _cacc(f, a0, a1, a2, b0, b1, b2, x, y, z):  # pragma: no cover - compiled
    # (x, y, z) + f (a x b): one term of a Leibniz sum, as kinematics._leibniz_step sums it
    return (x + f * (a1 * b2 - a2 * b1), y + f * (a2 * b0 - a0 * b2),
            z + f * (a0 * b1 - a1 * b0))


@_njit(_nrt=False)
def _shapes_ok(Sl, Cs, W, lam, cs):  # pragma: no cover - compiled
    # the shapes are the constants, the slots not negative (no wrap-around index)
    return Sl.shape[1] == SLOT and Sl.shape[2] == LANES and Cs.shape[1] == SLOT and \
        Cs.shape[2] == LANES and W.shape[0] == NSCR and W.shape[1] == LANES and lam >= 0 and \
        cs >= 0


@_njit(nogil=True, fastmath={"contract"}, _nrt=False)
def _screw(Sl, Cs, W, cst, st, lam, cs, ml):  # pragma: no cover - compiled
    # rotation and position of a screw step (revolute, continuous, prismatic, helical)
    if not _shapes_ok(Sl, Cs, W, lam, cs):
        return
    K = _consts(cst, st)
    kv = cst[st, KV]
    for s in range(ml):
        co, si, th = W[CO, s], W[SI, s], W[TH, s]
        for r in range(3):
            for c in range(3):
                W[RQ + 3 * r + c, s] = ((K[r * 11 + 5 + c] * co + K[r * 11 + 2 + c])
                                        + K[r * 11 + 8 + c] * si)
        for r in range(3):
            a0, a1, a2 = Sl[lam, ROT + 3 * r, s], Sl[lam, ROT + 3 * r + 1, s], Sl[lam, ROT + 3 * r + 2, s]
            f0 = a0 * K[0] + a1 * K[11] + a2 * K[22]  # s = A_l p
            u = a0 * K[1] + a1 * K[12] + a2 * K[23]   # the joint axis, world
            W[FR + r, s] = f0
            W[FR + 6 + r, s] = u
            Cs[cs, POS + r, s] = (Sl[lam, POS + r, s] + f0) + u * (kv * th)  # d = k_v θ u
            for c in range(3):
                Cs[cs, ROT + 3 * r + c, s] = (a0 * W[RQ + c, s] + a1 * W[RQ + 3 + c, s]
                                              + a2 * W[RQ + 6 + c, s])


def _make_screw_level(k):
    # level k of a screw step (k a compile-time constant: its sums unroll). The axis u is
    # fixed on the parent (u' = ω_l x u), and so is s = A_l p; d = k_v θ u, so that
    # d^(k+1) = k_v sum_i C(k+1, i) θ^(i) u^(k+1-i) (θ^(i) = q^(i), the joint's v levels)

    @_njit(nogil=True, fastmath={"contract"}, _nrt=False)
    def level(Sl, Cs, W, V, cst, st, lam, cs, iv, ml):  # pragma: no cover - compiled
        if not _shapes_ok(Sl, Cs, W, lam, cs) or V.shape[1] != 4 or V.shape[2] != LANES or iv < 0:
            return
        kw, kv = cst[st, KW], cst[st, KV]
        for s in range(ml):
            # acc = sum_j C(k, j) u^(k-j) qdot^(j); ω_c = ω_l + k_w acc
            g = V[iv, 0, s]
            m = FR + 9 * k + 6
            a0, a1, a2 = W[m, s] * g, W[m + 1, s] * g, W[m + 2, s] * g
            for j in range(1, k + 1):
                g = BINOM[k, j] * V[iv, j, s]
                m = FR + 9 * (k - j) + 6
                a0 += W[m, s] * g
                a1 += W[m + 1, s] * g
                a2 += W[m + 2, s] * g
            o = OMG + 3 * k
            Cs[cs, o, s] = a0 * kw + Sl[lam, o, s]
            Cs[cs, o + 1, s] = a1 * kw + Sl[lam, o + 1, s]
            Cs[cs, o + 2, s] = a2 * kw + Sl[lam, o + 2, s]
            # level k + 1 of s and u: Leibniz sums with the parent's ω
            w0, w1, w2 = Sl[lam, OMG, s], Sl[lam, OMG + 1, s], Sl[lam, OMG + 2, s]
            m = FR + 9 * k
            f0, f1, f2 = _cross(w0, w1, w2, W[m, s], W[m + 1, s], W[m + 2, s])
            h0, h1, h2 = _cross(w0, w1, w2, W[m + 6, s], W[m + 7, s], W[m + 8, s])
            for j in range(1, k + 1):
                f = BINOM[k, j]
                w = OMG + 3 * j
                w0, w1, w2 = Sl[lam, w, s], Sl[lam, w + 1, s], Sl[lam, w + 2, s]
                m = FR + 9 * (k - j)
                f0, f1, f2 = _cacc(f, w0, w1, w2, W[m, s], W[m + 1, s], W[m + 2, s], f0, f1, f2)
                h0, h1, h2 = _cacc(f, w0, w1, w2, W[m + 6, s], W[m + 7, s], W[m + 8, s],
                                   h0, h1, h2)
            m = FR + 9 * (k + 1)
            W[m, s], W[m + 1, s], W[m + 2, s] = f0, f1, f2
            W[m + 6, s], W[m + 7, s], W[m + 8, s] = h0, h1, h2
            # d^(k+1), from θ^(0) = θ (staged) and θ^(i) = v level i - 1
            g = W[TH, s]
            e0, e1, e2 = h0 * g, h1 * g, h2 * g
            for i in range(1, k + 2):
                g = BINOM[k + 1, i] * V[iv, i - 1, s]
                m = FR + 9 * (k + 1 - i) + 6
                e0 += W[m, s] * g
                e1 += W[m + 1, s] * g
                e2 += W[m + 2, s] * g
            o = LIN + 3 * k
            Cs[cs, o, s] = (Sl[lam, o, s] + f0) + e0 * kv
            Cs[cs, o + 1, s] = (Sl[lam, o + 1, s] + f1) + e1 * kv
            Cs[cs, o + 2, s] = (Sl[lam, o + 2, s] + f2) + e2 * kv

    return level


@_njit(nogil=True, fastmath={"contract"}, _nrt=False)
def _other(Sl, Cs, W, cst, st, lam, cs, ml):  # pragma: no cover - compiled
    # rotation and position of a step with the columns of A_c as directions (free flyer,
    # spherical, translation, planar); the joint's rotation RQ and translation TT are staged
    if not _shapes_ok(Sl, Cs, W, lam, cs):
        return
    K = _consts(cst, st)
    for s in range(ml):
        for r in range(3):
            a0, a1, a2 = Sl[lam, ROT + 3 * r, s], Sl[lam, ROT + 3 * r + 1, s], Sl[lam, ROT + 3 * r + 2, s]
            f0 = a0 * K[0] + a1 * K[4] + a2 * K[8]   # s = A_l p
            p0 = a0 * K[1] + a1 * K[5] + a2 * K[9]   # A_P = A_l R_P
            p1 = a0 * K[2] + a1 * K[6] + a2 * K[10]
            p2 = a0 * K[3] + a1 * K[7] + a2 * K[11]
            for c in range(3):
                x = p0 * W[RQ + c, s] + p1 * W[RQ + 3 + c, s] + p2 * W[RQ + 6 + c, s]
                Cs[cs, ROT + 3 * r + c, s] = x
                W[DR + 3 * c + r, s] = x  # D_c: column c of A_c
            dd = p0 * W[TT, s] + p1 * W[TT + 1, s] + p2 * W[TT + 2, s]  # d = A_P t
            W[FR + r, s] = f0
            W[FR + 3 + r, s] = dd
            Cs[cs, POS + r, s] = (Sl[lam, POS + r, s] + f0) + dd


@_njit(nogil=True, fastmath={"contract"}, _nrt=False)
def _other_level(Sl, Cs, W, lam, cs, k, ml):  # pragma: no cover - compiled
    # level k of a non-screw step (coefficients CW, CV staged); k is a run-time value here
    # (these steps are rare: one loop for all levels, not vectorised)
    if not _shapes_ok(Sl, Cs, W, lam, cs):
        return
    for s in range(ml):
        if k >= 1:  # D^(k) = sum_j C(k-1, j) ω_c^(j) x D^(k-1-j)
            for l in range(3):
                x = y = z = 0.0
                for j in range(k):
                    w = OMG + 3 * j
                    m = DR + 9 * (k - 1 - j) + 3 * l
                    x, y, z = _cacc(BINOM[k - 1, j], Cs[cs, w, s], Cs[cs, w + 1, s],
                                    Cs[cs, w + 2, s], W[m, s], W[m + 1, s], W[m + 2, s],
                                    x, y, z)
                m = DR + 9 * k + 3 * l
                W[m, s], W[m + 1, s], W[m + 2, s] = x, y, z
        a0 = a1 = a2 = 0.0
        b0 = b1 = b2 = 0.0
        for j in range(k + 1):
            f = BINOM[k, j]
            for l in range(3):
                m = DR + 9 * (k - j) + 3 * l
                g = f * W[CWR + 3 * j + l, s]
                h = f * W[CVR + 3 * j + l, s]
                d0, d1, d2 = W[m, s], W[m + 1, s], W[m + 2, s]
                a0 += d0 * g
                a1 += d1 * g
                a2 += d2 * g
                b0 += d0 * h
                b1 += d1 * h
                b2 += d2 * h
        o = OMG + 3 * k
        Cs[cs, o, s] = Sl[lam, o, s] + a0
        Cs[cs, o + 1, s] = Sl[lam, o + 1, s] + a1
        Cs[cs, o + 2, s] = Sl[lam, o + 2, s] + a2
        f0 = f1 = f2 = 0.0
        e0 = e1 = e2 = 0.0
        for j in range(k + 1):
            f = BINOM[k, j]
            w = OMG + 3 * j
            w0, w1, w2 = Sl[lam, w, s], Sl[lam, w + 1, s], Sl[lam, w + 2, s]
            m = FR + 9 * (k - j)
            f0, f1, f2 = _cacc(f, w0, w1, w2, W[m, s], W[m + 1, s], W[m + 2, s], f0, f1, f2)
            e0, e1, e2 = _cacc(f, w0, w1, w2, W[m + 3, s], W[m + 4, s], W[m + 5, s],
                               e0, e1, e2)
        e0, e1, e2 = e0 + b0, e1 + b1, e2 + b2
        m = FR + 9 * (k + 1)
        W[m, s], W[m + 1, s], W[m + 2, s] = f0, f1, f2
        W[m + 3, s], W[m + 4, s], W[m + 5, s] = e0, e1, e2
        o = LIN + 3 * k
        Cs[cs, o, s] = (Sl[lam, o, s] + f0) + e0
        Cs[cs, o + 1, s] = (Sl[lam, o + 1, s] + f1) + e1
        Cs[cs, o + 2, s] = (Sl[lam, o + 2, s] + f2) + e2



_sl0, _sl1, _sl2, _sl3 = (_make_screw_level(k) for k in range(NL))


@_njit(nogil=True, _nrt=False)
def _stage_other(W, Q, V, meta, st, ml):  # pragma: no cover - compiled
    # the joint's rotation (RQ), translation (TT) and the coefficient rows (CW, CV) of a
    # non-screw step, on the lanes
    rm, qr, iq, iv, tm = meta[st, ROTMODE], meta[st, QROT], meta[st, IQ], meta[st, IV], meta[st, TMODE]
    for s in range(ml):
        if rm == 1:
            R = quat_rotation(Q[qr, s], Q[qr + 1, s], Q[qr + 2, s], Q[qr + 3, s])
            for c in range(9):
                W[RQ + c, s] = R[c]
        else:
            for c in range(9):
                W[RQ + c, s] = 1.0 if c % 4 == 0 else 0.0
            if rm == 2:  # R_z: [[co, -si, 0], [si, co, 0], [0, 0, 1]]
                co, si = Q[qr, s], Q[qr + 1, s]
                W[RQ, s], W[RQ + 1, s], W[RQ + 3, s], W[RQ + 4, s] = co, -si, si, co
        for c in range(3):
            W[TT + c, s] = Q[iq + c, s] if (tm == 1 or (tm == 2 and c < 2)) else 0.0
    for part in range(2):
        col0, row0 = (TW0, CWR) if part == 0 else (TV0, CVR)
        for l in range(3):
            r_ = meta[st, col0 + l]
            for j in range(NL):
                for s in range(ml):
                    W[row0 + 3 * j + l, s] = V[iv + r_, j, s] if r_ >= 0 else 0.0


# sin and cos on the lanes, vectorised: x = k pi/2 + y with |y| <= pi/4 (Cody and Waite:
# pi/2 = HP1 + HP2 + HP3, HP1 and HP2 of 33 bits, so that k HP1 and k HP2 are exact for
# |k| < 2^20), then the Taylor polynomials of sin and cos on y to degree 15 and 16 (the
# first terms left out are below 1e-16 relative there); within about 1 ulp of libm.
# |x| > SINCOS_LIMIT (and NaN, inf) go to libm.
INV_HALF_PI = float.fromhex("0x1.45f306dc9c883p-1")
HP1 = float.fromhex("0x1.921fb54400000p+0")
HP2 = float.fromhex("0x1.0b4611a600000p-34")
HP3 = float.fromhex("0x1.3198a2e037073p-69")
SINCOS_LIMIT = 1e5
S1, S2, S3, S4 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
S5, S6, S7 = -1.0 / 39916800.0, 1.0 / 6227020800.0, -1.0 / 1307674368000.0
C1, C2, C3, C4 = 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0
C5, C6, C7 = 1.0 / 479001600.0, -1.0 / 87178291200.0, 1.0 / 20922789888000.0


@_njit(nogil=True, fastmath={"contract"}, _nrt=False)
def _sincos(W, Q, iq, ml):  # pragma: no cover - compiled
    # W[TH], W[CO], W[SI] = q, cos q, sin q of row iq of Q, on the lanes
    if W.shape[0] != NSCR or W.shape[1] != LANES or Q.shape[1] != LANES or iq < 0:
        return
    for s in range(ml):
        x = Q[iq, s]
        k = np.rint(x * INV_HALF_PI)
        y = ((x - k * HP1) - k * HP2) - k * HP3
        z = y * y
        sy = y + y * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * (S6 + z * S7))))))
        cy = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * (C6 + z * C7))))))
        quad = k - 4.0 * np.floor(k * 0.25)  # k mod 4
        sn = sy if quad == 0.0 else (cy if quad == 1.0 else (-sy if quad == 2.0 else -cy))
        cn = cy if quad == 0.0 else (-sy if quad == 1.0 else (-cy if quad == 2.0 else sy))
        W[TH, s], W[CO, s], W[SI, s] = x, cn, sn
    for s in range(ml):
        x = Q[iq, s]
        if not abs(x) <= SINCOS_LIMIT:
            W[CO, s], W[SI, s] = np.cos(x), np.sin(x)


@_njit(nogil=True, _nrt=False)
def _stage_screw(W, Q, meta, st, ml):  # pragma: no cover - compiled
    # cos, sin and angle of a screw joint on the lanes
    iq = meta[st, IQ]
    if meta[st, UNBOUNDED] == 1:
        has_d = meta[st, HAS_D] == 1
        for s in range(ml):
            co, si = Q[iq, s], Q[iq + 1, s]
            W[CO, s], W[SI, s] = co, si
            W[TH, s] = np.arctan2(si, co) if has_d else 0.0
    elif meta[st, HAS_ROT] == 1:
        _sincos(W, Q, iq, ml)
    else:
        for s in range(ml):
            W[TH, s], W[CO, s], W[SI, s] = Q[iq, s], 1.0, 0.0


@_njit(nogil=True, _nrt=False)
def _stage_inputs(Q, V, q, v1, v2, v3, v4, n, i0, m, checks, ml):  # pragma: no cover - compiled
    # samples i0..i0+m-1 onto the lanes (the last one repeated on lanes m..); returns how
    # many need the caller's checks
    nq, nv = q.shape[1], v1.shape[1]
    flagged = 0
    for s in range(ml):
        i = i0 + min(s, m - 1)
        # finite: every |x| <= the largest double (False for NaN and inf); independent
        # comparisons, no chain of additions
        fin = True
        for c in range(nq):
            x = q[i, c]
            Q[c, s] = x
            fin &= abs(x) <= FMAX
        if n > 0:
            for c in range(nv):
                x = v1[i, c]
                V[c, 0, s] = x
                fin &= abs(x) <= FMAX
        if n > 1:
            for c in range(nv):
                x = v2[i, c]
                V[c, 1, s] = x
                fin &= abs(x) <= FMAX
        if n > 2:
            for c in range(nv):
                x = v3[i, c]
                V[c, 2, s] = x
                fin &= abs(x) <= FMAX
        if n > 3:
            for c in range(nv):
                x = v4[i, c]
                V[c, 3, s] = x
                fin &= abs(x) <= FMAX
        bad = not fin
        for r in range(checks.shape[0]):
            ss = 0.0
            for c in range(checks[r, 0], checks[r, 0] + checks[r, 1]):
                ss += q[i, c] * q[i, c]
            if not abs(np.sqrt(ss) - 1.0) <= NORM_FLAG:  # also NaN
                bad = True
        if bad and s < m:
            flagged += 1
    return flagged


@_njit(nogil=True, _nrt=False)
def _write_block(Sl, nb, n, i0, m, pos, rot, lin, ang):  # pragma: no cover - compiled
    # the results of samples i0..i0+m-1 (bodies in slots 1..nb), written once, sample by
    # sample: each sample's outputs are contiguous in each of the four arrays (measured
    # faster than body by body, whose frames would stay in L1, on talos: 73 against 87 ns)
    for s in range(m):
        i = i0 + s
        for b in range(nb):
            cs = b + 1
            for c in range(3):
                pos[i, b, c] = Sl[cs, POS + c, s]
            for r in range(3):
                for c in range(3):
                    rot[i, b, r, c] = Sl[cs, ROT + 3 * r + c, s]
            for k in range(n):
                for c in range(3):
                    lin[i, b, k, c] = Sl[cs, LIN + 3 * k + c, s]
                    ang[i, b, k, c] = Sl[cs, OMG + 3 * k + c, s]


@njit(cache=True, nogil=True)
def forward_kernel(q, v1, v2, v3, v4, n, meta, cst, nb, pos, rot, lin, ang, lo, hi,
                   checks, Sl, W, V, Q):  # pragma: no cover - compiled
    """Fill samples lo..hi-1 of pos (N, nb, 3), rot (N, nb, 3, 3), lin, ang (N, nb, n, 3).

    Blocks of LANES samples go through the whole tree together (see the comment
    above); each body's results are written to the sample-major outputs once,
    after its step. Every sample is computed alone, in its own lane, by the same
    instructions (no state carried from one to the next), so that any split of the
    samples between calls or threads gives the same bits.

    Returns the number of samples whose inputs need the caller's checks: a
    non-finite entry of q, v1..vn, or a unit-norm block ``checks[r] = (iq, width)``
    of q off 1 by more than (slightly less than) ``EP_TOLERANCE``. The caller then
    runs its exact numpy checks (which raise the typed error); the results of
    those samples are whatever the arithmetic gives. `Sl`, `W`, `V`, `Q`: the
    scratch arrays (:func:`scratch`; any size, replaced when too small).
    """
    nsteps = meta.shape[0]
    nslots = nb + 1
    nvr = v1.shape[1]  # v rows a step may read (n = 0 passes a narrow dummy)
    for st in range(nsteps):
        nslots = max(nslots, meta[st, OUT] + 1)
        nvr = max(nvr, meta[st, IV] + 6)
    # the scratch (see the comment above LANES): the caller's when it is large enough (kept
    # from call to call, see scratch), else new
    if Sl.shape[0] < nslots:
        Sl = np.empty((nslots, SLOT, LANES))
    if V.shape[0] < nvr:
        V = np.empty((nvr, 4, LANES))
    if Q.shape[0] < q.shape[1]:
        Q = np.empty((q.shape[1], LANES))
    V[:] = 0.0                       # levels above n and rows beyond v stay 0
    Sl[0] = 0.0                      # the world
    Sl[0, ROT] = Sl[0, ROT + 4] = Sl[0, ROT + 8] = 1.0
    flagged = 0
    for i0 in range(lo, hi, LANES):
        m = min(LANES, hi - i0)
        ml = SMALL if m <= SMALL else LANES  # lanes computed: 4 for a block of 1..4 samples
        flagged += _stage_inputs(Q, V, q, v1, v2, v3, v4, n, i0, m, checks, ml)
        for st in range(nsteps):
            lam, cs, iv = meta[st, PARENT], meta[st, OUT], meta[st, IV]
            if meta[st, KIND] == 0:
                _stage_screw(W, Q, meta, st, ml)
                _screw(Sl, Sl, W, cst, st, lam, cs, ml)
                _sl0(Sl, Sl, W, V, cst, st, lam, cs, iv, ml)
                _sl1(Sl, Sl, W, V, cst, st, lam, cs, iv, ml)
                _sl2(Sl, Sl, W, V, cst, st, lam, cs, iv, ml)
                _sl3(Sl, Sl, W, V, cst, st, lam, cs, iv, ml)
            else:
                _stage_other(W, Q, V, meta, st, ml)
                _other(Sl, Sl, W, cst, st, lam, cs, ml)
                for k in range(NL):
                    _other_level(Sl, Sl, W, lam, cs, k, ml)
        _write_block(Sl, nb, n, i0, m, pos, rot, lin, ang)
    return flagged

def forward(meta, cst, nbodies, q, V, out, checks=None):
    """Fill `out` as :func:`mbkin.robot.tree.forward` does, from :func:`mbkin.robot.tree.pack`'s descriptions.

    `out`: (pos, rot, lin, ang), C-contiguous float arrays (N, nb, 3), (N, nb, 3, 3),
    (N, nb, n, 3), (N, nb, n, 3) (see :func:`mbkin.robot.tree.empty_outputs`); returned.
    See :func:`forward_checked` for `checks`.
    """
    return forward_checked(meta, cst, nbodies, q, V, out, checks)[0]


def forward_checked(meta, cst, nbodies, q, V, out, checks=None):
    """:func:`forward`, and whether the inputs passed the kernel's own checks.

    Parameters
    ----------
    checks : int array (k, 2), optional
        ``(iq, width)`` of the unit-norm blocks of q (quaternions, (cos, sin) pairs).

    Returns
    -------
    out, ok
        `ok` is False when some sample has a non-finite input or a norm block off 1
        by about ``EP_TOLERANCE`` or more: the caller must then run its exact checks.

    Large batches are split into contiguous ranges of samples, one per thread
    (:func:`mbkin._kernels.threads.get_num_threads`, through :mod:`.pool`); each
    sample is computed by one call of the same compiled loop, so the numbers do not
    depend on the thread count.
    """
    n = len(V)
    N = q.shape[0]
    if n == 4:
        v1, v2, v3, v4 = _readonly(V[0]), _readonly(V[1]), _readonly(V[2]), _readonly(V[3])
    else:
        dummy = _dummy(V[0].shape[1] if n else 1)
        vs = [_readonly(x) for x in V] + [dummy] * (4 - n)
        v1, v2, v3, v4 = vs
    chk = _NO_CHECKS if checks is None else checks
    args = (_readonly(q), v1, v2, v3, v4, n, meta, cst, int(nbodies)) + tuple(out)
    kern = forward_kernel
    work = N * meta.shape[0] * (n + 1)
    if work < _pool.MIN_WORK:
        flagged = kern(*args, 0, N, chk, *scratch(meta, nbodies, V[0].shape[1] if n else 1,
                                                  q.shape[1]))
    else:
        flagged = _pool.run_ranges(lambda lo, hi: kern(*args, lo, hi, chk, *scratch(
            meta, nbodies, V[0].shape[1] if n else 1, q.shape[1])), N, work)
    return out, flagged == 0


_LOCAL = threading.local()


def scratch(meta, nb, nv, nq):
    """The scratch arrays of :func:`forward_kernel` for these steps, kept per thread.

    Made once per thread and robot (a few tens of kB), so that a call on a few
    samples allocates nothing; returns ``(Sl, W, V, Q)``.
    """
    d = getattr(_LOCAL, "d", None)
    if d is None:
        d = _LOCAL.d = {}
    key = (id(meta), int(nb), int(nv), int(nq))
    got = d.get(key)
    if got is None or got[0] is not meta:
        if len(d) >= 16:
            d.clear()
        nslots = max(int(nb) + 1, int(meta[:, OUT].max(initial=0)) + 1)
        nvr = max(int(nv), int((meta[:, IV] + 6).max(initial=0)))
        got = d[key] = (meta, np.empty((nslots, SLOT, LANES)), np.empty((NSCR, LANES)),
                        np.empty((nvr, 4, LANES)), np.empty((int(nq), LANES)))
    return got[1:]


_F64 = np.dtype(np.float64)  # builtin dtypes are singletons: `is` is the cheap exact test
_NO_CHECKS = np.zeros((0, 2), dtype=np.int64)
_DUMMIES: dict = {}


def _dummy(nv):
    # a (1, nv) zero array standing for the derivative levels not given
    d = _DUMMIES.get(nv)
    if d is None:
        d = np.zeros((1, nv))  # never written: the kernel reads levels 1..n only
        _DUMMIES[nv] = d
    return d


def _readonly(x):
    # inputs as writable C-contiguous float64 arrays (the one compiled signature; the kernel
    # does not write to them): passed through when they are, copied otherwise (e.g. broadcast
    # views, which are read-only)
    if type(x) is np.ndarray and x.dtype is _F64:
        f = x.flags
        if f.c_contiguous and f.writeable:
            return x
    return np.array(x, dtype=np.float64, order="C")


def warm():
    """Compile :func:`forward_kernel` and :func:`point_kernel` for the argument types mbkin
    passes (on no samples), e.g. on :func:`mbkin._kernels.prefetch`'s background thread."""
    from .tree_layout import NCONST, NMETA

    z2 = np.zeros((0, 1))
    meta = np.zeros((0, NMETA), dtype=np.int64)
    cst = np.zeros((0, NCONST))
    outs = (np.empty((0, 1, 3)), np.empty((0, 1, 3, 3)), np.empty((0, 1, 1, 3)),
            np.empty((0, 1, 1, 3)))
    forward_kernel(z2, z2, z2, z2, z2, 4, meta, cst, 1, *outs, 0, 0, _NO_CHECKS,
                   *scratch(meta, 1, 1, 1))
    Rp = np.zeros((3, 4))
    Rp.flags.writeable = False
    point_kernel(*outs, 0, Rp, 0.0, 0.0, 0.0, np.empty((0, 2, 3)))


def one_entries():
    """The one-sample entries (:mod:`.tree_one`), imported on first use: not in :func:`warm`'s
    load (they add some 0.3 s to a warm start and 3 s to the first compilation)."""
    from . import tree_one

    return tree_one
