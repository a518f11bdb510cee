"""A slider-crank built joint by joint, solved level by level with the sparse Jacobian.

crank (0.1 m) on a revolute joint to the ground, rod (0.3 m) with a spherical joint on
the crank and a universal joint on the slider, slider on a prismatic joint along world
x; the crank angle is driven, theta = 2 t [rad]. 18 coordinates, 18 equations.
Each level solves J x^(k) = rhs_k (k = 1 velocity .. 4 snap) with one sparse LU, and
the slider's motion is compared with the closed form x = a cos(theta) +
sqrt(b^2 - a^2 sin^2(theta)).

Run:  python examples/slider_crank_by_hand.py
"""

import numpy as np
import scipy.sparse.linalg as spla

import mbkin

a, b, w = 0.1, 0.3, 2.0                         # crank and rod length [m], crank rate [rad/s]
m = mbkin.Mechanism()
m.add_body("crank", position=(a / 2, 0, 0))      # initial poses: crank along x (theta = 0)
m.add_body("rod", position=(a + b / 2, 0, 0))
m.add_body("slider", position=(a + b, 0, 0))
m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "crank", (-a / 2, 0, 0), (0, 0, 1), name="A")
m.add_spherical("crank", (a / 2, 0, 0), "rod", (-b / 2, 0, 0), name="B")
m.add_universal("rod", (b / 2, 0, 0), (0, 1, 0), "slider", (0, 0, 0), (0, 0, 1), name="C")
m.add_prismatic("ground", (0, 0, 0), (1, 0, 0), "slider", (0, 0, 0), (1, 0, 0), name="D")
m.add_driver("A", [0.0, w])                      # theta(t) = w t
print(m, "\n", m.constraint_names()[:6], "...")

t = 0.4                                          # [s]
q = mbkin.assemble(m, q_guess=m.q0(), t=t)       # Newton position analysis
lu = spla.splu(m.jacobian(q, "pi").tocsc())      # one factorisation for every level
x = np.zeros((m.n_bodies, 4, 6))
for k in range(1, 5):
    x[:, k - 1] = lu.solve(m.rhs(q, x, k, t)).reshape(m.n_bodies, 6)

# the closed form of the slider's x, differentiated independently: a degree-12 polynomial
# fitted to exact positions around t (Taylor coefficients k! c_k)
def slider_x(tt):
    th = w * tt
    return a * np.cos(th) + np.sqrt(b**2 - (a * np.sin(th)) ** 2)


dt = 0.02 * np.arange(-12, 13)                   # [s]
c = np.polynomial.polynomial.polyfit(dt, slider_x(t + dt), 12)
ref = [c[1], 2 * c[2], 6 * c[3], 24 * c[4]]
i = m.body_index("slider")
print(f"slider x at t = {t} s: {q[7 * i]:.9f} m (closed form {slider_x(t):.9f} m)")
for k, name, unit in zip(range(4), ("velocity", "acceleration", "jerk", "snap"),
                         ("m/s", "m/s^2", "m/s^3", "m/s^4")):
    print(f"slider {name:>12}: {x[i, k, 0]: .9f} {unit:6} (closed form: {ref[k]: .9f})")
