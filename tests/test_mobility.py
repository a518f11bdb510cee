"""mbkin.mobility and the rank-revealing factorisation: counts of known mechanisms, against dense SVD."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import scipy.sparse as sp

import mbkin
from mbkin._rank import RankFactor
from mbkin.bench.mobility import fourbar_chain

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EZ = (0.0, 0.0, 1.0)


def _ep_z(angle):
    return (np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2))


def _dense_rank(J):
    """Rank of the row-equilibrated dense J by SVD (independent of _rank)."""
    A = J.toarray() if sp.issparse(J) else np.asarray(J, float)
    if A.size == 0 or not np.abs(A).max() > 0:
        return 0
    rmax = np.abs(A).max(axis=1)
    A = A[rmax > 1e-13 * rmax.max()]                 # rows of rounding noise are zero rows
    A = A / np.abs(A).max(axis=1, keepdims=True)
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > 1e-8 * s[0]))


def _joint_rows(m):
    drivers = {j.driver_row for j in m.joints.values() if j.driver_row is not None}
    return np.array([i for i in range(m.n_constraints) if i not in drivers], dtype=int)


def _check_against_svd(m, q, rep):
    J = m.jacobian(q).toarray()
    n = J.shape[1]
    assert rep.dof == n - _dense_rank(J[_joint_rows(m)])
    assert rep.undriven == n - _dense_rank(J)
    keep = [i for i, name in enumerate(m.constraint_names()) if name not in set(rep.redundant)]
    assert len(keep) == _dense_rank(J) == _dense_rank(J[keep])   # minimal, rank unchanged


# --- mechanisms -------------------------------------------------------------------------

def parallelogram(crank_angle, driven=True):
    """Parallelogram four-bar (crank = rocker = 0.2 m, coupler = ground = 0.5 m), revolutes about z."""
    a, g = 0.2, 0.5
    m = mbkin.Mechanism()
    m.add_body("crank", ep=_ep_z(crank_angle))
    m.add_body("coupler", position=(a * np.cos(crank_angle), a * np.sin(crank_angle), 0.0))
    m.add_body("rocker", position=(g, 0.0, 0.0), ep=_ep_z(crank_angle))
    m.add_revolute("ground", (0, 0, 0), EZ, "crank", (0, 0, 0), EZ, name="A")
    m.add_revolute("crank", (a, 0, 0), EZ, "coupler", (0, 0, 0), EZ, name="B")
    m.add_revolute("coupler", (g, 0, 0), EZ, "rocker", (a, 0, 0), EZ, name="C")
    m.add_revolute("ground", (g, 0, 0), EZ, "rocker", (0, 0, 0), EZ, name="D")
    if driven:
        m.add_driver("A", [0.0, 1.0])
    return m


def slider_crank_dead_centre(drive="slider"):
    """Slider-crank with crank 0.1 m, rod 0.3 m, slider on the x axis, at the dead centre (all along x)."""
    a, b = 0.1, 0.3
    m = mbkin.Mechanism()
    m.add_body("crank")
    m.add_body("rod", position=(a, 0.0, 0.0))
    m.add_body("slider", position=(a + b, 0.0, 0.0))
    m.add_revolute("ground", (0, 0, 0), EZ, "crank", (0, 0, 0), EZ, name="A")
    m.add_revolute("crank", (a, 0, 0), EZ, "rod", (0, 0, 0), EZ, name="B")
    m.add_revolute("rod", (b, 0, 0), EZ, "slider", (0, 0, 0), EZ, name="C")
    m.add_prismatic("ground", (0, 0, 0), (1, 0, 0), "slider", (0, 0, 0), (1, 0, 0), name="S")
    m.add_driver("S" if drive == "slider" else "A", [0.0, 0.1])
    return m


ROD_AXIS = np.array([0.79, -0.61, -0.07]) / np.linalg.norm([0.79, -0.61, -0.07])


def ball_rod(length=0.5):
    """A rod between a ball joint and a spherical joint to the ground: it can only spin.

    The rod's frame is turned so that its axis is body z; its ends are fixed points.
    """
    z = ROD_AXIS
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    m = mbkin.Mechanism()
    centre = np.array([0.1, 0.2, 0.3])
    m.add_body("rod", position=centre, ep=mbkin.rotation_to_ep(R))
    m.add_spherical("ground", centre - length / 2 * z, "rod", (0, 0, -length / 2), name="ball")
    m.add_spherical("ground", centre + length / 2 * z, "rod", (0, 0, length / 2), name="socket")
    return m


def rssr_with_rod():
    """The shipped RSSR with its coupler as a body on two ball joints: 2 dof, 1 driver."""
    base = mbkin.load_mechanism("rssr")
    j = base.joints
    q = base.q0()
    m = mbkin.Mechanism()
    for k, b in enumerate(base.body_names):
        m.add_body(b, position=q[7 * k:7 * k + 3], ep=q[7 * k + 3:7 * k + 7])
    dist = [jj for jj in j.values() if jj.kind == "distance"][0]
    Q = q.reshape(-1, 7)
    pts = []
    for b, s in ((dist.body_i, dist.point_i), (dist.body_j, dist.point_j)):
        k = base.body_names.index(b)
        pts.append(Q[k, :3] + mbkin.ep_to_rotation(Q[k, 3:]) @ s)
    mid = 0.5 * (pts[0] + pts[1])
    m.add_body("coupler", position=mid)
    for jj in j.values():
        if jj.kind == "revolute":
            m.add_revolute(jj.body_i, jj.point_i, jj.axis_i, jj.body_j, jj.point_j, jj.axis_j,
                           name=jj.name)
    m.add_spherical(dist.body_i, dist.point_i, "coupler", pts[0] - mid, name="S1")
    m.add_spherical(dist.body_j, dist.point_j, "coupler", pts[1] - mid, name="S2")
    m.add_driver("A", [0.0, 1.0])
    return m, (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])


# --- known mobility ---------------------------------------------------------------------

def test_planar_fourbar_of_revolutes_in_space(kernel):
    m = mbkin.load_mechanism("fourbar")
    rep = mbkin.mobility(m)
    assert (rep.gruebler, rep.dof, rep.undriven) == (-2, 1, 0)
    assert len(rep.redundant) == 3 and not rep.singular
    _check_against_svd(m, rep.q, rep)
    assert len(rep.free_motions) == 1 and rep.free_motions[0].startswith("driven by A.driver[0]")


def test_bennett_linkage(kernel):
    m = mbkin.load_mechanism("bennett")
    rep = mbkin.mobility(m)
    assert (rep.gruebler, rep.dof, rep.undriven, len(rep.redundant)) == (-2, 1, 0, 3)
    assert not rep.singular
    _check_against_svd(m, rep.q, rep)
    # no planar symmetry: no two of the four joint axes are parallel in the world
    Q = rep.q.reshape(-1, 7)
    axes = []
    for jj in m.joints.values():
        b = jj.body_i
        A = np.eye(3) if b == "ground" else mbkin.ep_to_rotation(Q[m.body_index(b), 3:])
        axes.append(A @ jj.axis_i)
    for i in range(4):
        for k in range(i + 1, 4):
            assert np.linalg.norm(np.cross(axes[i], axes[k])) > 0.4


def test_parallelogram_change_point_is_singular(kernel):
    rep = mbkin.mobility(parallelogram(0.0))
    assert rep.singular and rep.dof == 2 and rep.undriven == 1
    assert rep.singular_rows and set(rep.singular_bodies) <= {"crank", "coupler", "rocker"}
    assert rep.singular_bodies
    _check_against_svd(parallelogram(0.0), rep.q, rep)
    rep2 = mbkin.mobility(parallelogram(np.radians(60.0)))
    assert not rep2.singular and (rep2.dof, rep2.undriven, len(rep2.redundant)) == (1, 0, 3)


def test_slider_crank_dead_centre(kernel):
    m = slider_crank_dead_centre("slider")
    rep = mbkin.mobility(m)
    assert rep.singular and rep.undriven == 1 and rep.dof == 1
    assert "S.driver[0]" in rep.singular_rows
    _check_against_svd(m, rep.q, rep)
    rep2 = mbkin.mobility(slider_crank_dead_centre("crank"))          # the crank passes it
    assert not rep2.singular and rep2.undriven == 0 and rep2.dof == 1


def test_stewart_gough(kernel):
    m = mbkin.load_mechanism("stewart")
    rep = mbkin.mobility(m)
    assert (rep.gruebler, rep.dof, rep.undriven, rep.redundant, rep.singular) == (6, 6, 0, [], False)
    _check_against_svd(m, rep.q, rep)
    assert len(rep.free_motions) == 6


def test_rod_on_two_balls_spins_and_is_named(kernel):
    m = ball_rod()
    rep = mbkin.mobility(m)
    assert (rep.gruebler, rep.dof, rep.undriven, rep.singular) == (0, 1, 1, False)
    _check_against_svd(m, m.q0(), rep)
    (text,) = rep.free_motions
    u = ROD_AXIS * np.sign(ROD_AXIS[np.argmax(np.abs(ROD_AXIS))])
    assert text.startswith("undriven: rod: rotation about its own axis")
    assert "(" + ", ".join(f"{c:.3g}" for c in u) + ")" in text
    assert "[body (0, 0, 1)]" in text and "ball and socket" in text


def test_rssr_with_a_rod_body_names_its_spin(kernel):
    m, axis = rssr_with_rod()
    rep = mbkin.mobility(m)
    assert (rep.dof, rep.undriven, rep.singular) == (2, 1, False)
    _check_against_svd(m, rep.q, rep)
    assert rep.free_motions[0].startswith("undriven: coupler: rotation about its own axis")
    u = axis * np.sign(axis[np.argmax(np.abs(axis))])
    assert "(" + ", ".join(f"{c:.3g}" for c in u) + ")" in rep.free_motions[0]
    assert rep.free_motions[1].startswith("driven by A.driver[0]")


@pytest.mark.parametrize("name", ["fourbar", "slider_crank", "rssr", "bennett", "delta"])
def test_shipped_models_against_dense_svd(name, kernel):
    m = mbkin.load_mechanism(name)
    rep = mbkin.mobility(m)
    _check_against_svd(m, rep.q, rep)
    assert rep.fully_driven


# --- at scale -----------------------------------------------------------------------------

@pytest.mark.parametrize("loops", [100, 1000])
def test_chain_of_fourbars_redundancy(loops, kernel):
    m = fourbar_chain(loops)
    rep = mbkin.mobility(m, m.q0())
    assert (rep.gruebler, rep.dof, rep.undriven, rep.singular) == (1 - 3 * loops, 1, 0, False)
    assert len(rep.redundant) == 3 * loops
    assert rep.n_coordinates == 6 * (2 * loops + 1)


def test_chain_of_ten_thousand_fourbars_redundancy(kernel):
    m = fourbar_chain(10000)
    J = m.jacobian(m.q0())
    nb = m.n_bodies
    F = RankFactor(J, np.repeat(np.arange(nb), 6), np.repeat(np.arange(2 * nb), 3))
    assert J.shape == (5 * 30001 + 1, 6 * 20001)
    assert F.rank == 6 * nb and F.dependent_rows.size == 3 * 10000
    assert F.kernel == kernel


# --- the factorisation ---------------------------------------------------------------------

def test_rank_factor_against_dense_svd(kernel):
    rng = np.random.default_rng(7)
    for _ in range(150):
        m, n = (int(v) for v in rng.integers(1, 25, 2))
        r = int(rng.integers(0, min(m, n) + 1))
        A = (rng.standard_normal((m, r)) * (rng.random((m, r)) < 0.6)) @ \
            (rng.standard_normal((r, n)) * (rng.random((r, n)) < 0.6))
        groups = rng.integers(0, max(1, n // 3), n)
        F = RankFactor(sp.csr_matrix(A), groups=groups, priority=rng.integers(0, 2, m))
        rank = _dense_rank(A) if np.abs(A).max() > 0 else 0
        assert F.rank == rank
        keep = np.setdiff1d(np.arange(m), F.dependent_rows)
        assert keep.size == rank and (_dense_rank(A[keep]) if rank else 0) == rank
        X = F.null_vectors()
        assert X.shape == (n, n - rank)
        if X.size:
            assert np.abs(A @ X).max() <= 1e-9 * max(1.0, np.abs(X).max()) * max(1.0, np.abs(A).max())
            assert np.linalg.matrix_rank(X) == n - rank
        W = F.left_null_vectors(F.dependent_rows)
        if W.size:
            assert np.abs(W.T @ A).max() <= 1e-9 * max(1.0, np.abs(W).max()) * max(1.0, np.abs(A).max())
        b = A @ rng.standard_normal(n)
        x, res = F.solve(b)
        assert np.abs(A @ x - b).max() <= 1e-9 * (1.0 + np.abs(b).max()) * max(1.0, np.abs(x).max())


def _random_sparse_with_dependencies(rng):
    m, n = (int(v) for v in rng.integers(1, 30, 2))
    A = sp.random(m, n, density=rng.uniform(0.05, 0.6), random_state=int(rng.integers(1 << 30)))
    A = A.toarray()
    if m > 2:
        A[-1] = A[0] - 2.0 * A[1]                 # cancellations: exact and rounding zeros
    return A, rng.integers(0, max(1, n // 3), n), (rng.integers(0, 2, m) if rng.random() < 0.5
                                                  else None)


def test_rank_factor_twins_agree_bitwise():
    # the compiled front loop does the numpy reference's operations in the same order: the
    # same pivots, dependent rows and free columns, the same U and M to the last bit
    from mbkin import _kernels

    rng = np.random.default_rng(11)
    cases = [_random_sparse_with_dependencies(rng) for _ in range(200)]
    m = fourbar_chain(100)
    J = m.jacobian(m.q0())
    cases.append((J, np.arange(J.shape[1]) // 6, None))
    for A, groups, prio in cases:
        F = {}
        for kind in ("numpy", "compiled"):
            with _kernels.use(kind):
                F[kind] = RankFactor(sp.csr_matrix(A), groups=groups, priority=prio)
                assert F[kind].kernel == kind
        a, c = F["numpy"], F["compiled"]
        for name in ("pivot_rows", "pivot_cols", "dependent_rows", "free_cols", "_U", "_M",
                     "_meta"):
            assert np.array_equal(getattr(a, name), getattr(c, name)), name
        assert a.min_pivot == c.min_pivot
        X = a.null_vectors()
        if X.size:
            assert np.abs(X - c.null_vectors()).max() <= 1e-12 * max(1.0, np.abs(X).max())
        b = np.asarray(A @ rng.standard_normal(A.shape[1])).ravel()
        x, x2 = a.solve(b)[0], c.solve(b)[0]
        assert np.abs(x - x2).max() <= 1e-12 * max(1.0, np.abs(x).max())
        W = a.left_null_vectors(a.dependent_rows)
        assert np.abs(W - c.left_null_vectors(c.dependent_rows)).max(initial=0.0) \
            <= 1e-12 * max(1.0, np.abs(W).max(initial=0.0))
        fr_a, fr_c = a.fronts, c.fronts
        assert len(fr_a) == len(fr_c) == a._meta.shape[0]
        for f, g in zip(fr_a, fr_c):
            assert np.array_equal(f.M, g.M) and np.array_equal(f.U, g.U)
            assert f.U.shape == (f.prows.size, f.cols.size) and f.M.shape == (f.nprows.size, f.prows.size)
            assert np.array_equal(np.sort(np.concatenate([f.pc, f.npc])), np.arange(f.cols.size))


def test_rank_factor_pickles(kernel):
    import pickle

    m = fourbar_chain(3)
    J = m.jacobian(m.q0())
    F = RankFactor(J, np.arange(J.shape[1]) // 6)
    G = pickle.loads(pickle.dumps(F))
    assert G.kernel == F.kernel == kernel and G.rank == F.rank
    b = np.asarray(J @ np.linspace(-1.0, 1.0, J.shape[1])).ravel()
    assert np.array_equal(G.solve(b)[0], F.solve(b)[0])


def test_rank_factor_prefers_priority_rows_as_pivots(kernel):
    # rows 0 and 2 are equal: the dependent one is the row without priority
    A = sp.csr_matrix(np.array([[1.0, 2.0], [0.0, 1.0], [1.0, 2.0]]))
    assert RankFactor(A, priority=[0, 0, 1]).dependent_rows.tolist() == [0]
    assert RankFactor(A, priority=[1, 0, 0]).dependent_rows.tolist() == [2]


# --- other constrained systems (the closure protocol) -----------------------------------

class PlanarLoop:
    """A planar four-bar in joint coordinates: angles (th1, th2, th3), loop closure 2 rows."""

    links = (0.1, 0.35, 0.25, 0.3)

    def _pts(self, q):
        a, b, c, g = self.links
        s = np.cumsum(q)
        return a * np.exp(1j * s[0]) + b * np.exp(1j * s[1]) + c * np.exp(1j * s[2]) - g, s

    def constraint_names(self):
        return ["loop.x", "loop.y"]

    def residual(self, q):
        z, _ = self._pts(q)
        return np.array([z.real, z.imag])

    def jacobian(self, q):
        a, b, c, g = self.links
        s = np.cumsum(q)
        terms = np.array([a * np.exp(1j * s[0]), b * np.exp(1j * s[1]), c * np.exp(1j * s[2])])
        dz = np.array([1j * terms[k:].sum() for k in range(3)])      # d z / d q_k
        return np.array([dz.real, dz.imag])

    def q0(self):
        from scipy.optimize import brentq

        def f(th2):
            q = np.array([np.radians(30.0), th2, 0.0])
            z, s = self._pts(q)
            # choose th3 so that the rocker ends at the ground pivot, then close th2
            a, b, c, g = self.links
            p = a * np.exp(1j * s[0]) + b * np.exp(1j * s[1])
            return abs(p - g) - c

        th2 = brentq(f, -2.0, -0.05)
        a, b, c, g = self.links
        s1 = np.radians(30.0)
        p = a * np.exp(1j * s1) + b * np.exp(1j * (s1 + th2))
        th3 = np.angle(g - p) - (s1 + th2)
        return np.array([s1, th2, th3])

    def driver_rows(self, q):
        return ["th1.actuated[0]"], np.array([[1.0, 0.0, 0.0]])


def test_protocol_object_in_joint_coordinates():
    loop = PlanarLoop()
    q = loop.q0()
    assert np.abs(loop.residual(q)).max() < 1e-12
    rep = mbkin.mobility(loop, q)
    assert (rep.gruebler, rep.dof, rep.undriven, rep.redundant, rep.singular) == (1, 1, 0, [], False)
    assert rep.free_motions[0].startswith("driven by th1.actuated[0]: v[")


# --- errors and the command ----------------------------------------------------------------

def test_mobility_refuses_a_non_mechanism():
    with pytest.raises(mbkin.InputError, match="m: expected"):
        mbkin.mobility(object())
    with pytest.raises(mbkin.InputError, match="q: expected shape"):
        mbkin.mobility(mbkin.load_mechanism("fourbar"), np.zeros(3))


def _run_check(*args):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "mbkin", "check", *args], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=300)


def test_check_exit_codes(tmp_path):
    ok = _run_check("fourbar")
    assert ok.returncode == 0, ok.stderr
    assert "verdict: fully driven, not singular" in ok.stdout
    assert "redundant rows       3" in ok.stdout
    toml = tmp_path / "rod.toml"
    toml.write_text(textwrap.dedent("""\
        [[body]]
        name = "rod"
        position = [0.5, 0.0, 0.0]
        [[joint]]
        name = "ball"
        type = "spherical"
        body_i = "ground"
        point_i = [0.0, 0.0, 0.0]
        body_j = "rod"
        point_j = [-0.5, 0.0, 0.0]
        [[joint]]
        name = "socket"
        type = "spherical"
        body_i = "ground"
        point_i = [1.0, 0.0, 0.0]
        body_j = "rod"
        point_j = [0.5, 0.0, 0.0]
        """))
    bad = _run_check(str(toml))
    assert bad.returncode == 1, bad.stderr
    assert "rod: rotation about its own axis (1, 0, 0)" in bad.stdout
    # a robot: its mechanism; the rod's axis is (0.04, 0, 0.66) / |.|, its joint points' offset
    leg = _run_check(os.path.join("models", "cassie_leg.xml"))
    assert leg.returncode == 1, leg.stderr
    assert "undriven: achilles_rod: rotation about its own axis (0.0605, 0, 0.998) [body " \
        "(0.0605, 0, 0.998)], the line through achilles_rod and achilles" in leg.stdout
    missing = _run_check(str(tmp_path / "none.toml"))
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1


# --- the messages of assemble name what the report names -----------------------------------

def _undriven_texts(rep):
    return [f[len("undriven: "):] for f in rep.free_motions if f.startswith("undriven: ")]


@pytest.mark.parametrize("how", ["assemble", "analyze"])
def test_singular_assembly_names_the_rows_and_motion_of_the_report(how, kernel):
    for m in (parallelogram(0.0), slider_crank_dead_centre("slider")):
        rep = mbkin.mobility(m)
        assert rep.singular and rep.singular_rows
        with pytest.raises(mbkin.SingularConfigurationError) as ei:
            if how == "assemble":
                mbkin.assemble(m)
            else:
                mbkin.analyze(m, np.linspace(0.0, 0.1, 5))
        assert ei.value.constraints == rep.singular_rows
        text = str(ei.value)
        assert "rows involved: " + ", ".join(rep.singular_rows) in text
        for motion in _undriven_texts(rep):
            assert motion in text


def test_undriven_errors_name_the_free_motion(kernel):
    m, _ = rssr_with_rod()                      # 17 rows on 18 coordinates: the coupler spins
    (spin,) = _undriven_texts(mbkin.mobility(m))
    with pytest.raises(mbkin.MbkinError, match="not fully driven") as ei:
        mbkin.assemble(m)
    assert spin in str(ei.value) and "its own axis" in spin
    with pytest.raises(mbkin.MbkinError, match="not fully driven") as ei:
        mbkin.analyze(m, np.linspace(0.0, 0.1, 3))
    assert spin in str(ei.value)
    rod = ball_rod()                            # 6 rows on 6 coordinates, rank 5
    (spin,) = _undriven_texts(mbkin.mobility(rod))
    for run in (lambda: mbkin.assemble(rod), lambda: mbkin.analyze(rod, [0.0, 0.1])):
        with pytest.raises(mbkin.SingularConfigurationError) as ei:
            run()
        assert spin in str(ei.value) and "rank 5 < 6" in str(ei.value)


# --- a closure in joint coordinates (robot.closure, issue 13) --------------------------------

def test_cassie_leg_closure_names_the_rod_spin():
    robot = mbkin.load_robot(os.path.join(ROOT, "models", "cassie_leg.xml"))
    robot.add_loop("revolute", "plantar_rod", [0.065, 0.0, -0.285], "toe", [-0.05, 0.0, 0.015],
                   [0, 1, 0], [0, 1, 0], name="plantar_pin")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cl = robot.closure(["hip_roll", "hip_pitch", "knee", "toe_motor"])
    rep = mbkin.mobility(cl)
    q = cl.q0()
    J = cl.jacobian(q)
    _, D = cl.driver_rows(q)
    n = J.shape[1]
    assert rep.gruebler == n - J.shape[0]
    assert rep.dof == n - _dense_rank(J)
    assert rep.undriven == n - _dense_rank(np.vstack([J, D])) == 1
    assert not rep.singular and rep.note == ""       # the singularity test ran (q' closed)
    (spin,) = _undriven_texts(rep)
    # the rod hangs on a ball joint at (0.02, 0, 0.33) and is pinned at (-0.02, 0, -0.33),
    # rod frame [m]: it spins about the line between them
    u = np.array([0.04, 0.0, 0.66]) / np.hypot(0.04, 0.66)
    assert spin.startswith("achilles_rod: rotation about its own axis")     # joint_points
    assert spin.endswith("the line through achilles_rod and achilles")
    assert "[body (" + ", ".join(f"{c:.3g}" if abs(c) >= 5e-4 else "0" for c in u) + ")]" in spin
