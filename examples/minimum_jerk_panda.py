"""Minimum-jerk point-to-point motion of the Panda's hand, with exact gradients from mbkin.

The seven arm joints follow q(t) = q_a + (q_b - q_a) s(t/T) + sum_i c_i phi_i(t/T), rest to
rest (s the quintic 10 x^3 - 15 x^4 + 6 x^5; phi_i = x^3 (1 - x)^3 P_i(2x - 1), P_i Legendre,
vanish with their first two derivatives at both ends). The free coefficients c minimise

    cost(c) = int_0^T |hand jerk(t)|^2 dt        (Gauss-Legendre quadrature) [m^2/s^5]

with scipy.optimize (L-BFGS-B), once with the exact gradient of
``robot.motion_derivatives`` (chain rule through q, v, a and jerk of the samples) and once
with scipy's finite-difference gradient. Iterations, time and final cost are printed, and a
plot of the hand jerk before and after is saved (``--plot FILE``, else a temporary folder).

Run: python examples/minimum_jerk_panda.py [--samples 60] [--basis 4] [--plot jerk.png]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
from numpy.polynomial import Legendre, Polynomial
from scipy.optimize import minimize

import mbkin

FRAME, OFFSET = "panda_hand", np.array([0.0, 0.0, 0.1])  # a point 10 cm along the hand's z [m]
ARM = 7  # the arm joints of the Panda (the two finger joints stay put)


class Problem:
    """The discretised minimum-jerk problem: cost and exact gradient in the coefficients c."""

    def __init__(self, robot, duration=2.0, samples=60, basis=4):
        self.robot, self.T = robot, float(duration)  # [s]
        x, w = np.polynomial.legendre.leggauss(samples)
        tau = (x + 1.0) / 2.0  # nodes in (0, 1)
        self.t, self.w = tau * self.T, w * self.T / 2.0  # [s], quadrature weights [s]
        self.qa = robot.q0.copy()
        self.qb = robot.q0.copy()
        self.qb[:ARM] += np.array([0.9, -0.5, 0.6, -0.7, 0.4, 0.8, -0.6])  # [rad]
        # time derivatives 0..3 of s and of the basis at the nodes: (4, samples), (4, basis, samples)
        s = Polynomial([0, 0, 0, 10, -15, 6])
        bump = Polynomial([0, 0, 0, 1]) * Polynomial([1, -1]) ** 3
        phis = [bump * Legendre.basis(i, domain=[0, 1]).convert(kind=Polynomial) for i in range(basis)]
        self.S = np.array([s.deriv(k)(tau) / self.T ** k if k else s(tau) for k in range(4)])
        self.Phi = np.array([[p.deriv(k)(tau) / self.T ** k if k else p(tau) for p in phis]
                             for k in range(4)])
        self.shape = (basis, ARM)

    def states(self, c):
        """q (samples, nq), v, a, jerk (samples, nv) of the coefficients c (basis * 7,)."""
        C = np.reshape(c, self.shape)
        out = []
        for k in range(4):
            x = np.zeros((len(self.t), self.robot.nq))
            x[:, :ARM] = np.outer(self.S[k], self.qb[:ARM] - self.qa[:ARM]) + self.Phi[k].T @ C
            if k == 0:
                x[:, ARM:] = self.qa[ARM:]
                x[:, :ARM] += self.qa[:ARM]
            out.append(x)
        return out

    def cost(self, c):
        """int |hand jerk|^2 dt, [m^2/s^5]."""
        jerk = self.robot.motion(*self.states(c)).point(FRAME, OFFSET).jerk  # (samples, 3)
        return float(self.w @ np.sum(jerk ** 2, axis=1))

    def cost_and_gradient(self, c):
        """The cost and its exact gradient (basis * 7,) from the sensitivities of the hand jerk."""
        sens = self.robot.motion_derivatives(*self.states(c))
        jerk = sens.motion.point(FRAME, OFFSET).jerk  # (samples, 3) [m/s^3]
        ps = sens.point(FRAME, OFFSET)
        r = 2.0 * self.w[:, None] * jerk  # d cost / d jerk(t)
        # d jerk / d c_(i, j) = sum_k d jerk / d x_k[joint j] * Phi_k,i(t), x_k = q, v, a, jerk
        grad = np.zeros(self.shape)
        for k, wrt in enumerate(("q", "v", "a", "jerk")):
            dj = np.einsum("tr,trj->tj", r, ps.partial(3, wrt)[:, :, :ARM])  # (samples, 7)
            grad += self.Phi[k] @ dj
        return float(self.w @ np.sum(jerk ** 2, axis=1)), grad.ravel()

    def hand_jerk(self, c):
        """|hand jerk| at the nodes, [m/s^3]."""
        return np.linalg.norm(self.robot.motion(*self.states(c)).point(FRAME, OFFSET).jerk, axis=1)


def optimise(problem, exact):
    c0 = np.zeros(int(np.prod(problem.shape)))
    t0 = time.perf_counter()
    if exact:
        res = minimize(problem.cost_and_gradient, c0, jac=True, method="L-BFGS-B")
    else:
        res = minimize(problem.cost, c0, jac=None, method="L-BFGS-B")  # 2-point differences
    return res, time.perf_counter() - t0


def save_plot(problem, results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    c0 = np.zeros(int(np.prod(problem.shape)))
    ax.plot(problem.t, problem.hand_jerk(c0), "k--", label="before (quintic in joint space)")
    for (label, res), style in zip(results, ("-", ":")):
        ax.plot(problem.t, problem.hand_jerk(res.x), style, lw=2, label=f"after ({label})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|hand jerk| [m/s$^3$]")
    ax.legend()
    fig.tight_layout()
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(suffix=".png", dir=folder)  # complete file or none
    os.close(fd)
    try:
        fig.savefig(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
        plt.close(fig)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=60, help="quadrature nodes (default: 60)")
    ap.add_argument("--basis", type=int, default=4, help="free coefficients per joint (default: 4)")
    ap.add_argument("--duration", type=float, default=2.0, help="duration T [s] (default: 2)")
    ap.add_argument("--plot", default=None, help="PNG file (default: in a new temporary folder)")
    args = ap.parse_args(argv)
    robot = mbkin.load_robot("panda")
    problem = Problem(robot, args.duration, args.samples, args.basis)
    c0 = np.zeros(int(np.prod(problem.shape)))
    print(f"panda, hand point {OFFSET.tolist()} m in {FRAME}: {problem.shape[0]} x {ARM} coefficients, "
          f"{args.samples} nodes, T = {args.duration:g} s; cost before {problem.cost(c0):.6g} m^2/s^5")
    problem.cost_and_gradient(c0)  # compile the kernels before timing
    results = []
    for label, exact in (("exact gradient", True), ("finite differences", False)):
        res, dt = optimise(problem, exact)
        results.append((label, res))
        print(f"  {label:<19} iterations {res.nit:4d}  cost evaluations {res.nfev:5d}  "
              f"time {dt:7.3f} s  final cost {res.fun:.6g} m^2/s^5")
    path = args.plot or os.path.join(tempfile.mkdtemp(prefix="mbkin_"), "minimum_jerk_panda.png")
    print(f"plot: {save_plot(problem, results, path)}")
    return problem, results


if __name__ == "__main__":
    main()
