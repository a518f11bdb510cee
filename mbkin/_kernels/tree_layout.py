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
