"""A rigid-body motion with a known angular-velocity polynomial, for finite-difference tests.

The rotation history is obtained by integrating A_dot = w~ A numerically (DOP853, tight
tolerances), never by the formulas under test.
"""

import numpy as np
from scipy.integrate import solve_ivp

# five-point central difference: f'(0) = (f(-2h) - 8 f(-h) + 8 f(h) - f(2h)) / (12 h) + O(h^4)
STENCIL = np.array([-2.0, -1.0, 1.0, 2.0])
WEIGHTS = np.array([1.0, -8.0, 8.0, -1.0]) / 12.0


def central_difference(f_of_t, t0, h):
    """Derivative at t0 of an array-valued function by the five-point stencil."""
    return sum(w * f_of_t(t0 + s * h) for s, w in zip(STENCIL, WEIGHTS)) / h


class Motion:
    """r(t) and w(t) polynomials (world), A(t) integrated from A(0) = A0."""

    def __init__(self, rng, degree=4, scale=1.0):
        self.cw = rng.normal(size=(degree + 1, 3)) * scale  # w(t) = sum c_k t^k
        self.cr = rng.normal(size=(degree + 2, 3))           # r(t) = sum d_k t^k
        self.A0 = random_rotation(rng)[1]

    @staticmethod
    def _poly_derivative(c, t, k):
        # k-th derivative of sum_j c_j t^j, c (deg+1, 3)
        out = np.zeros(3)
        for j in range(k, len(c)):
            f = np.prod(np.arange(j - k + 1, j + 1)) if k else 1.0
            out = out + f * c[j] * t ** (j - k)
        return out

    def omega(self, t, k=0):
        """k-th derivative of the world angular velocity at t."""
        return self._poly_derivative(self.cw, t, k)

    def angular(self, t, n=4):
        """[w, w', w'', w'''][:n] at t, (n, 3)."""
        return np.array([self.omega(t, k) for k in range(n)]).reshape(n, 3)

    def r(self, t, k=0):
        return self._poly_derivative(self.cr, t, k)

    def linear(self, t, n=4):
        return np.array([self.r(t, k) for k in range(1, n + 1)]).reshape(n, 3)

    def rotation(self, times):
        """A(t) at the given times, (len(times), 3, 3), integrated from t = 0."""
        times = np.atleast_1d(np.asarray(times, dtype=float))

        def rhs(t, y):
            A = y.reshape(3, 3)
            w = self.omega(t)
            S = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
            return (S @ A).ravel()

        out = np.empty((len(times), 3, 3))
        order = np.argsort(times)
        sol = solve_ivp(rhs, (0.0, float(times.max()) + 1e-9), self.A0.ravel(), method="DOP853",
                        t_eval=times[order], rtol=1e-13, atol=1e-14)
        out[order] = sol.y.T.reshape(-1, 3, 3)
        return out


def random_rotation(rng, shape=()):
    """Unit Euler parameters (scalar first, e0 >= 0) and their rotation matrices, by scipy."""
    from scipy.spatial.transform import Rotation

    n = int(np.prod(shape)) if shape else 1
    R = Rotation.random(n, random_state=rng)
    xyzw = R.as_quat()
    ep = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    ep *= np.where(ep[:, :1] < 0, -1.0, 1.0)
    return ep.reshape(shape + (4,)), R.as_matrix().reshape(shape + (3, 3))
