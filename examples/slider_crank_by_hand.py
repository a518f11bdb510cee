"""A slider-crank built joint by joint, solved level by level with the sparse Jacobian.

crank (0.1 m) on a revolute joint to the ground, rod (0.3 m) with a spherical joint on
the crank and a universal joint on the slider, slider on a prismatic joint along world
x; the crank angle is driven, theta = 2 t [rad]. 18 coordinates, 18 equations.
Each level solves J x^(k) = rhs_k (k = 1 velocity .. 4 snap) with one sparse LU, and
the slider's motion is compared with the closed form x = a cos(theta) +
sqrt(b^2 - a^2 sin^2(theta)).

Run:  python examples/slider_crank_by_hand.py
"""

from math import factorial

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

# the closed form of the slider's x, differentiated exactly and independently of mbkin:
# Taylor series in tau = t' - t. With theta = w t', cos(theta0 + w tau) has the
# coefficients w^k cos(theta0 + k pi/2) / k!, and b^2 - a^2 sin^2(theta) =
# b^2 - a^2/2 + a^2/2 cos(2 theta); the series of its square root s = sqrt(u) follows
# from s^2 = u: s_k = (u_k - sum_{j=1}^{k-1} s_j s_(k-j)) / (2 s_0). Derivative k = k! x_k.
def slider_x(tt):
    th = w * tt
    return a * np.cos(th) + np.sqrt(b**2 - (a * np.sin(th)) ** 2)


def slider_derivatives(tt, n=4):
    """[x', x'', x''', x''''] of the closed form at tt [s], exact up to rounding."""
    th0 = w * tt
    cos_k = [w**k * np.cos(th0 + k * np.pi / 2) / factorial(k) for k in range(n + 1)]
    u = [(a * a / 2) * (2 * w) ** k * np.cos(2 * th0 + k * np.pi / 2) / factorial(k)
         for k in range(n + 1)]
    u[0] += b * b - a * a / 2
    s = [np.sqrt(u[0])]
    for k in range(1, n + 1):
        s.append((u[k] - sum(s[j] * s[k - j] for j in range(1, k))) / (2 * s[0]))
    return [factorial(k) * (a * cos_k[k] + s[k]) for k in range(1, n + 1)]


ref = slider_derivatives(t)
i = m.body_index("slider")
print(f"slider x at t = {t} s: {q[7 * i]:.9f} m (closed form {slider_x(t):.9f} m)")
for k, name, unit in zip(range(4), ("velocity", "acceleration", "jerk", "snap"),
                         ("m/s", "m/s^2", "m/s^3", "m/s^4")):
    rel = abs(x[i, k, 0] - ref[k]) / abs(ref[k])
    print(f"slider {name:>12}: {x[i, k, 0]: .12f} {unit:6} (closed form: {ref[k]: .12f}, "
          f"relative difference {rel:.1e})")
