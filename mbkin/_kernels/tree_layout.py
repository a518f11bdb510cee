"""The packed step description read by the compiled tree kernel (private; numpy only).

:func:`mbkin.robot.tree.pack` writes it, :func:`mbkin._kernels.tree.forward_kernel`
reads it; this module holds only the column numbers both agree on, so that
neither imports the other (and the numpy side never imports numba).

Integer description of a step, ``meta`` (nsteps, NMETA), int64:

========  ====================================================================
column    meaning
========  ====================================================================
KIND      0 screw (one direction: the joint axis), 1 other (the columns of A_c)
PARENT    frame slot of the parent λ
OUT       frame slot written (the child c)
IQ, IV    first index of the joint in q and in v
HAS_ROT   1 when the step rotates
HAS_D     1 when the step translates (d != 0)
UNBOUNDED 1 for a continuous joint ((cos, sin) in q)
ROTMODE   0 A_c = A_P, 1 unit quaternion [x, y, z, w] at q[QROT:QROT + 4],
          2 planar (cos, sin) at q[QROT:QROT + 2]
QROT      see ROTMODE
TMODE     0 no translation, 1 t = q[IQ:IQ + 3], 2 t = (q[IQ], q[IQ + 1], 0)
TW0..+2   the row of the joint's v multiplying direction l in ω (-1: none)
TV0..+2   the same in d'
========  ====================================================================

Float constants, ``cst`` (nsteps, NCONST): the row-major (3, ncols) block K of
the step's constant columns (the numpy ``Step.KT`` transposed, ncols = 11 for a
screw, its cos and sin blocks zero for a sliding one, 4 for the others), zero-padded to 33
entries, then k_w (column KW) and k_v (column KV).
"""

(KIND, PARENT, OUT, IQ, IV, HAS_ROT, HAS_D, UNBOUNDED, ROTMODE, QROT, TMODE,
 TW0, TV0) = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 14)
NMETA = 17
KW, KV = 33, 34
NCONST = 35

# The scratch of the compiled kernel (see the comment above its engine): samples per block,
# rows of a frame slot (r, A row-major, ω^(0..3), r^(1..4)) and of the step being computed
# (numba caches the kernel by the file tree.py: after editing these, delete
# mbkin/_kernels/__pycache__).
LANES = 16
SMALL = 4   # lanes computed for a block of at most 4 samples (a call on a few samples)
SLOT = 36
POS, ROT, OMG, LIN = 0, 3, 12, 24
FR = 0      # FR + 9 k + 3 row + c: the k-th derivative of s (row 0), d (1), u (2)
DR = 45     # DR + 9 k + 3 l + c: the k-th derivative of column l of A_c
CWR = 81    # CWR + 3 j + l: the coefficient of D_l in level j of ω (non-screw steps)
CVR = 93    # CVR + 3 j + l: the same in d'
CO, SI, TH = 105, 106, 107  # cos, sin and angle of a screw joint
RQ = 108    # RQ + 3 r + c: the joint's own rotation (non-screw steps); for screws the
            # rotation K2 + cos K3 + sin K4
TT = 117    # TT + c: the joint's translation t (non-screw steps)
NSCR = 120
NL = 4      # levels computed: a level depends on the lower ones only, so lower orders
            # take the first levels of the same numbers
