"""Table-driven bad-input suite (issue 14): every public function refuses what it cannot use.

Each case calls one public function with one bad argument (the others good) and asserts
the exception type (an :class:`mbkin.MbkinError` subclass, never a raw TypeError,
OverflowError, KeyError ...) and that the message names the argument. The tables are
built by substituting each value of a table of bad values for each argument of a table of
calls, so a new public function gets the whole treatment by adding one row.
"""

import math
import os
import pathlib

import numpy as np
import pytest

import mbkin
from mbkin import InputError, MbkinError

# --- bad values for an array argument of trailing shape `tail` -------------------------------


def _good(tail):
    return np.full(tuple(tail), 0.25)


def _bad_arrays(tail):
    """(label, value) pairs, each wrong for an array argument of trailing shape `tail`."""
    g = _good(tail)
    wrong = tuple(tail[:-1]) + (tail[-1] + 1,) if tail else None
    big = g.tolist()
    if tail:
        flat = big
        while isinstance(flat[0], list):
            flat = flat[0]
        flat[0] = 10 ** 400
    else:
        big = 10 ** 400
    out = [
        ("complex", g + 1e-3j),
        ("complex_list", (g + 0j).tolist()),
        ("nan", np.where(g == g, np.nan, g)),
        ("inf", np.where(g == g, np.inf, g)),
        ("neg_inf", np.where(g == g, -np.inf, g)),
        ("bool", np.ones(tuple(tail), dtype=bool)),
        ("str", "abc"),
        ("str_array", np.full(tuple(tail), "1.0")),
        ("bytes", b"\x00\x01\x02"),
        ("none", None),
        ("dict", {"a": 1}),
        ("object", np.full(tuple(tail), object(), dtype=object)),
        ("huge_int", big),
        ("datetime", np.full(tuple(tail), np.datetime64("2020-01-01"))),
        # fuzz (issue 14's second pass): numpy hands over the values hidden under a mask
        ("masked", np.ma.masked_array(g, mask=np.ones(tuple(tail), dtype=bool))),
    ]
    if wrong is not None:
        out += [("wrong_shape", np.zeros(wrong)), ("scalar", 1.0),
                ("ragged", [[1.0, 2.0], [3.0]])]
    return out


EP = np.array([1.0, 0.0, 0.0, 0.0])
R = np.eye(3)
V3 = np.array([0.1, 0.2, 0.3])
LIN = np.zeros((2, 3))


def _body():
    return mbkin.BodyMotion(V3, R, LIN, LIN)


# (function label, callable, {arg: good value}, {arg: trailing shape}) -- every argument
# listed in the shapes dict gets every bad value of _bad_arrays
API = [
    ("skew", mbkin.skew, {"v": V3}, {"v": (3,)}),
    ("ep_to_rotation", mbkin.ep_to_rotation, {"ep": EP}, {"ep": (4,)}),
    ("rotation_to_ep", mbkin.rotation_to_ep, {"A": R}, {"A": (3, 3)}),
    ("ep_G", mbkin.ep_G, {"ep": EP}, {"ep": (4,)}),
    ("ep_E", mbkin.ep_E, {"ep": EP}, {"ep": (4,)}),
    ("ep_normalize", mbkin.ep_normalize, {"ep": EP}, {"ep": (4,)}),
    ("ep_from_pin", mbkin.ep_from_pin, {"quat_xyzw": EP[[1, 2, 3, 0]]}, {"quat_xyzw": (4,)}),
    ("ep_to_pin", mbkin.ep_to_pin, {"ep": EP}, {"ep": (4,)}),
    ("BodyMotion", mbkin.BodyMotion,
     {"position": V3, "rotation": R, "linear": LIN, "angular": LIN},
     {"position": (3,), "rotation": (3, 3), "linear": (2, 3), "angular": (2, 3)}),
    ("BodyMotion.from_local", mbkin.BodyMotion.from_local,
     {"position": V3, "rotation": R, "linear": LIN, "angular_local": LIN},
     {"position": (3,), "rotation": (3, 3), "linear": (2, 3), "angular_local": (2, 3)}),
    ("rotation_derivatives", mbkin.rotation_derivatives, {"rotation": R, "angular": LIN},
     {"rotation": (3, 3), "angular": (2, 3)}),
    ("angular_to_local", mbkin.angular_to_local, {"rotation": R, "angular": LIN},
     {"rotation": (3, 3), "angular": (2, 3)}),
    ("angular_to_world", mbkin.angular_to_world, {"rotation": R, "angular_local": LIN},
     {"rotation": (3, 3), "angular_local": (2, 3)}),
    ("vector_derivatives", mbkin.vector_derivatives,
     {"rotation": R, "angular": LIN, "v_local": V3},
     {"rotation": (3, 3), "angular": (2, 3), "v_local": (3,)}),
    ("point_motion", lambda s_local: mbkin.point_motion(_body(), s_local), {"s_local": V3},
     {"s_local": (3,)}),
    ("point_jacobian", mbkin.point_jacobian, {"ep": EP, "s_local": V3},
     {"ep": (4,), "s_local": (3,)}),
    ("vector_jacobian", mbkin.vector_jacobian, {"ep": EP, "v_local": V3},
     {"ep": (4,), "v_local": (3,)}),
    ("planar.rotation", mbkin.planar.rotation, {"phi": 0.3}, {"phi": ()}),
    ("planar.rotation_derivative", mbkin.planar.rotation_derivative, {"phi": 0.3},
     {"phi": ()}),
    ("planar.point_position", mbkin.planar.point_position,
     {"position": V3[:2], "phi": 0.3, "s_local": V3[:2]},
     {"position": (2,), "phi": (), "s_local": (2,)}),
    ("planar.point_jacobian", mbkin.planar.point_jacobian, {"phi": 0.3, "s_local": V3[:2]},
     {"phi": (), "s_local": (2,)}),
    ("planar.point_motion", mbkin.planar.point_motion,
     {"position": V3[:2], "phi": 0.3, "linear": LIN[:, :2], "angular": LIN[:, 0],
      "s_local": V3[:2]},
     {"position": (2,), "phi": (), "linear": (2, 2), "angular": (2,), "s_local": (2,)}),
]


def _pendulum():
    m = mbkin.Mechanism()
    m.add_body("link", position=(0.5, 0, 0))
    m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "link", (-0.5, 0, 0), (0, 0, 1), name="A")
    m.add_driver("A", [0.0, 1.0])
    return m


def _undriven():
    m = mbkin.Mechanism()
    m.add_body("link", position=(0.5, 0, 0))
    m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "link", (-0.5, 0, 0), (0, 0, 1), name="A")
    return m


def _mech_calls():
    """Calls on a Mechanism (built fresh by each call) and on the solvers."""
    q = _pendulum().q0()

    def add(method, **kw):
        def call(**bad):
            m = _pendulum()
            m.add_body("other", position=(1.0, 0, 0))
            args = dict(kw)
            args.update(bad)
            return getattr(m, method)(**args)
        return call

    def meth(method, **kw):
        def call(**bad):
            args = dict(kw)
            args.update(bad)
            return getattr(_pendulum(), method)(**args)
        return call

    rev = {"body_i": "link", "point_i": V3, "axis_i": (0, 0, 1.0), "body_j": "other",
           "point_j": V3, "axis_j": (0, 0, 1.0)}
    sph = {"body_i": "link", "point_i": V3, "body_j": "other", "point_j": V3}
    return [
        ("Mechanism.add_body", meth("add_body", name="b2"), {"position": V3, "ep": EP},
         {"position": (3,), "ep": (4,)}),
        ("Mechanism.add_revolute", add("add_revolute", **rev), {},
         {"point_i": (3,), "axis_i": (3,), "point_j": (3,), "axis_j": (3,)}),
        ("Mechanism.add_prismatic", add("add_prismatic", **rev), {},
         {"point_i": (3,), "axis_i": (3,), "point_j": (3,), "axis_j": (3,)}),
        ("Mechanism.add_cylindrical", add("add_cylindrical", **rev), {},
         {"point_i": (3,), "axis_i": (3,), "point_j": (3,), "axis_j": (3,)}),
        ("Mechanism.add_universal", add("add_universal", **dict(rev, axis_j=(1.0, 0, 0))), {},
         {"point_i": (3,), "axis_i": (3,), "point_j": (3,), "axis_j": (3,)}),
        ("Mechanism.add_spherical", add("add_spherical", **sph), {},
         {"point_i": (3,), "point_j": (3,)}),
        ("Mechanism.add_weld", add("add_weld", **sph), {},
         {"point_i": (3,), "point_j": (3,), "frame_i": (3, 3), "frame_j": (3, 3)}),
        ("Mechanism.add_distance", add("add_distance", length=0.3, **sph), {},
         {"point_i": (3,), "point_j": (3,), "length": ()}),
        ("Mechanism.residual", meth("residual"), {"q": q, "t": 0.0}, {"q": (7,), "t": ()}),
        ("Mechanism.jacobian", meth("jacobian"), {"q": q}, {"q": (7,)}),
        ("Mechanism.rhs", meth("rhs", order=1), {"q": q, "x": None, "t": 0.0},
         {"q": (7,), "t": ()}),
        ("Mechanism.integrate", meth("integrate"), {"q": q, "dx": np.zeros(6)},
         {"q": (7,), "dx": (6,)}),
        ("Mechanism.flipped_joints", meth("flipped_joints"), {"q": q}, {"q": (7,)}),
        ("assemble", lambda **kw: mbkin.assemble(_pendulum(), **kw), {"q_guess": q, "t": 0.0},
         {"q_guess": (7,), "t": ()}),
        ("analyze", lambda **kw: mbkin.analyze(_pendulum(), **kw),
         {"times": np.linspace(0, 0.1, 3), "q0": q}, {"times": (3,), "q0": (7,)}),
    ]


OPTIONAL = ("q_guess", "q0", "frame_i", "frame_j", "x")


def _array_cases():
    cases = []
    for label, fn, good, shapes in API + _mech_calls():
        for arg, tail in shapes.items():
            for bad_label, bad in _bad_arrays(tail):
                if bad_label == "none" and arg in OPTIONAL:
                    continue
                cases.append(pytest.param(fn, good, arg, bad, id=f"{label}-{arg}-{bad_label}"))
    return cases


@pytest.mark.parametrize("fn, good, arg, bad", _array_cases())
def test_array_argument_refused(fn, good, arg, bad):
    kw = dict(good)
    kw[arg] = bad
    with pytest.raises(MbkinError) as info:
        fn(**kw)
    assert arg in str(info.value), str(info.value)


# --- scalars, counts, tolerances, choices, names ---------------------------------------------

BAD_SCALARS = [("list", [0.0, 1.0]), ("str", "0"), ("none", None), ("nan", float("nan")),
               ("inf", float("inf")), ("bool", True), ("complex", 1 + 0j),
               ("huge_int", 10 ** 400), ("array", np.array([0.0])), ("dict", {"t": 0})]
BAD_TOLS = [("nan", float("nan")), ("negative", -1e-9), ("zero", 0.0), ("inf", float("inf")),
            ("str", "1e-9"), ("none", None), ("list", [1e-9]), ("complex", 1e-9 + 0j),
            ("bool", True)]
BAD_COUNTS = [("zero", 0), ("negative", -1), ("float", 2.5), ("float_int", 10.0),
              ("bool", True), ("str", "10"), ("none", None), ("huge", 10 ** 30),
              ("array", np.array([3]))]
BAD_ORDERS = [("negative", -1), ("five", 5), ("float", 2.0), ("bool", True), ("str", "2"),
              ("none", None), ("array", np.array([2]))]
BAD_WRT = [("array", np.array(["pi", "p"])), ("list", ["pi"]), ("none", None), ("q", "q"),
           ("bytes", b"pi"), ("int", 1)]
BAD_NAMES = [("none", None), ("float", 1.5), ("bytes", b"link"), ("list", ["link"]),
             ("array", np.array(["link"])), ("missing", "no_such_body"), ("index", 99),
             ("bool", True), ("empty", "")]


def _scalar_cases():
    def solve(fn):
        return lambda **kw: fn(_pendulum(), **kw)

    q = _pendulum().q0()
    times = np.linspace(0, 0.1, 3)
    targets = [
        ("assemble-t", solve(mbkin.assemble), {}, "t", BAD_SCALARS),
        ("residual-t", lambda **kw: _pendulum().residual(q, **kw), {}, "t", BAD_SCALARS),
        ("rhs-t", lambda **kw: _pendulum().rhs(q, None, 1, **kw), {}, "t", BAD_SCALARS),
        ("assemble-tol", solve(mbkin.assemble), {}, "tol", BAD_TOLS),
        ("analyze-tol", solve(mbkin.analyze), {"times": times}, "tol", BAD_TOLS),
        ("assemble-max_iter", solve(mbkin.assemble), {}, "max_iter", BAD_COUNTS),
        ("analyze-max_iter", solve(mbkin.analyze), {"times": times}, "max_iter", BAD_COUNTS),
        ("analyze-order", solve(mbkin.analyze), {"times": times}, "order", BAD_ORDERS),
        ("rhs-order", lambda **kw: _pendulum().rhs(q, None, **kw), {}, "order", BAD_ORDERS),
        ("point_jacobian-wrt", lambda **kw: mbkin.point_jacobian(EP, V3, **kw), {}, "wrt",
         BAD_WRT),
        ("vector_jacobian-wrt", lambda **kw: mbkin.vector_jacobian(EP, V3, **kw), {}, "wrt",
         BAD_WRT),
        ("Mechanism.jacobian-wrt", lambda **kw: _pendulum().jacobian(q, **kw), {}, "wrt",
         BAD_WRT),
        ("rotation_derivatives-local",
         lambda **kw: mbkin.rotation_derivatives(R, LIN, **kw), {}, "local",
         [("str", "yes"), ("none", None), ("array", np.array([True, False]))]),
        ("body_index-body", lambda **kw: _pendulum().body_index(**kw), {}, "body", BAD_NAMES),
        ("add_body-name", lambda **kw: _pendulum().add_body(**kw), {}, "name",
         BAD_NAMES[:5] + [("ground", "ground"), ("dup", "link"), ("empty", "")]),
        ("add_spherical-body_i",
         lambda **kw: _pendulum().add_spherical(point_i=V3, body_j="ground", point_j=V3, **kw),
         {}, "body_i", BAD_NAMES),
        ("add_driver-joint_name", lambda **kw: _pendulum().add_driver(motion=[0.0], **kw), {},
         "joint_name", BAD_NAMES[:5] + [("missing", "Z")]),
        ("add_driver-motion", lambda **kw: _undriven().add_driver("A", **kw), {}, "motion",
         [("str", "abc"), ("none", None), ("complex", [1j]), ("nan", [float("nan")]),
          ("empty", []), ("2d", [[0.0, 1.0]]), ("bool", [True]), ("huge", [10 ** 400])]),
        ("add_revolute-name",
         lambda **kw: _pendulum().add_revolute("ground", V3, (0, 0, 1), "link", V3, (0, 0, 1),
                                              **kw),
         {}, "name", [("float", 1.5), ("bytes", b"B"), ("list", ["B"]), ("dup", "A"),
                      ("empty", "")]),
    ]
    out = []
    for label, fn, good, arg, table in targets:
        for bad_label, bad in table:
            out.append(pytest.param(fn, good, arg, bad, id=f"{label}-{bad_label}"))
    return out


@pytest.mark.parametrize("fn, good, arg, bad", _scalar_cases())
def test_scalar_argument_refused(fn, good, arg, bad):
    kw = dict(good)
    kw[arg] = bad
    with pytest.raises(MbkinError) as info:
        fn(**kw)
    assert arg.split("-")[-1] in str(info.value), str(info.value)


AXES = [("none", None), ("zero", (0.0, 0.0, 0.0)), ("tiny", (1e-300, 0.0, 0.0)),
        ("2d", (1.0, 0.0)), ("4d", (1.0, 0.0, 0.0, 0.0))]


@pytest.mark.parametrize("method", ["add_revolute", "add_prismatic", "add_cylindrical",
                                    "add_universal"])
@pytest.mark.parametrize("which", ["axis_i", "axis_j"])
@pytest.mark.parametrize("label, axis", AXES, ids=[a for a, _ in AXES])
def test_bad_axis_refused(method, which, label, axis):
    m = _pendulum()
    m.add_body("other", position=(1.0, 0, 0))
    kw = {"body_i": "link", "point_i": V3, "axis_i": (0, 0, 1.0), "body_j": "other",
          "point_j": V3, "axis_j": (1.0, 0, 0) if method == "add_universal" else (0, 0, 1.0)}
    kw[which] = axis
    with pytest.raises(InputError, match=which):
        getattr(m, method)(**kw)


# --- paths and names of files ----------------------------------------------------------------

BAD_PATHS = [("none", None, "path"), ("int", 3, "path"), ("list", ["fourbar"], "path"),
             ("bytes", b"fourbar", "bytes"), ("float", 1.5, "path"), ("empty", "", "path"),
             ("nul", "four\x00bar", "path"), ("dict", {"a": 1}, "path"),
             ("missing", "no_such_model", "no_such_model"),
             ("dir", "/", "/")]


@pytest.mark.parametrize("label, value, word", BAD_PATHS, ids=[b[0] for b in BAD_PATHS])
def test_load_mechanism_bad_path(label, value, word):
    with pytest.raises(MbkinError) as info:
        mbkin.load_mechanism(value)
    assert word in str(info.value)


def test_load_mechanism_pathlike_ok():
    m = mbkin.load_mechanism(pathlib.Path(mbkin.models.model_path("fourbar")))
    assert m.n_bodies == 3


ROBOT_PATHS = BAD_PATHS[:-2] + [("missing", "no_such_robot", "no_such_robot"),
                                ("bytes_panda", b"panda", "bytes")]


@pytest.mark.parametrize("label, value, word", ROBOT_PATHS, ids=[b[0] for b in ROBOT_PATHS])
def test_load_robot_bad_name(label, value, word):
    with pytest.raises(MbkinError) as info:
        mbkin.load_robot(value)
    assert word in str(info.value)


@pytest.mark.parametrize("value", [None, 3, "panda", object(), np.zeros(3)],
                         ids=["none", "int", "str", "object", "array"])
def test_robot_from_model_bad(value):
    with pytest.raises(InputError, match="model"):
        mbkin.Robot.from_model(value)


# --- results that would overflow -------------------------------------------------------------

@pytest.mark.parametrize("scale", [1e200, 1e300, 1.7e308, 1e-11])
def test_ep_normalize_extreme_scales(scale):
    got = mbkin.ep_normalize(np.array([1.0, 1.0, 0.0, 0.0]) * scale)
    assert np.allclose(got, [math.sqrt(0.5), math.sqrt(0.5), 0, 0], rtol=0, atol=1e-15)


def test_ep_normalize_mixed_batch():
    got = mbkin.ep_normalize([[1e200, 1e200, 0, 0], [0, 0, 3e-5, 4e-5]])
    assert np.allclose(got, [[0.5 ** 0.5, 0.5 ** 0.5, 0, 0], [0, 0, 0.6, 0.8]], atol=1e-15)


@pytest.mark.parametrize("scale", [0.0, 1e-13, 1e-200, 1e-310])
def test_ep_normalize_refuses_norm_below_1e_12(scale):
    with pytest.raises(InputError, match="ep"):
        mbkin.ep_normalize(np.array([1.0, 1.0, 0.0, 0.0]) * scale)


def test_assemble_q_guess_extreme_ep_scale():
    m = _pendulum()
    q = m.q0()
    q[3:7] *= 1e200
    got = mbkin.assemble(m, q)
    assert np.allclose(np.linalg.norm(got[3:7]), 1.0, atol=1e-12)


def test_complex_never_silently_dropped():
    # the example: the imaginary part used to vanish
    with pytest.raises(InputError, match="complex"):
        mbkin.skew(np.array([1 + 1e-3j, 2, 3]))


def test_integers_in_float_range_still_accepted():
    assert np.array_equal(mbkin.skew([1, 2, 3]) @ [4, 5, 6], np.cross([1, 2, 3], [4, 5, 6]))
    assert np.array_equal(mbkin.skew(np.array([2 ** 60, 0, 0], dtype=np.int64))[1, 2],
                          -float(2 ** 60))


def test_float32_accepted_as_float64():
    got = mbkin.ep_to_rotation(np.array([1, 0, 0, 0], dtype=np.float32))
    assert got.dtype == np.float64 and np.array_equal(got, np.eye(3))


def test_path_helpers_accept_pathlike(tmp_path):
    from mbkin._validate import as_path
    assert as_path(tmp_path, "path") == os.fspath(tmp_path)


# --- results objects: Solution, RobotMotion ---------------------------------------------------

BAD_KEYS = [("none", None), ("float", 1.5), ("bytes", b"x"), ("list", ["a"]),
            ("array", np.array(["a"])), ("dict", {"a": 1}), ("missing", "nope"), ("bool", True),
            ("huge", 10 ** 400)]


@pytest.fixture(scope="module")
def solution():
    m = mbkin.load_mechanism("rssr")
    return mbkin.analyze(m, np.linspace(0, 0.1, 3))


@pytest.fixture(scope="module")
def motion():
    r = mbkin.load_robot("double_pendulum")
    return r.motion(r.q0, np.zeros(r.nv))


@pytest.mark.parametrize("label, key", BAD_KEYS, ids=[k for k, _ in BAD_KEYS])
@pytest.mark.parametrize("what", ["sol.body", "sol.point", "mo.body", "mo.frame", "mo.point"])
def test_result_lookup_refused(solution, motion, what, label, key):
    call = {"sol.body": lambda: solution.body(key), "sol.point": lambda: solution.point(key),
            "mo.body": lambda: motion.body(key), "mo.frame": lambda: motion.frame(key),
            "mo.point": lambda: motion.point(key, (0.0, 0.0, 0.0))}[what]
    with pytest.raises(MbkinError):
        call()


# --- second fuzz (issue 14): classes the first pass did not cover -----------------------------

def test_unmasked_masked_array_accepted():
    v = np.ma.masked_array([0.1, 0.2, 0.3], mask=False)
    assert np.array_equal(mbkin.skew(v), mbkin.skew([0.1, 0.2, 0.3]))


W_BIG = np.full((4, 3), 1e200)   # finite, but w x w overflows to inf
OVERFLOWS = [
    ("rotation_derivatives", lambda: mbkin.rotation_derivatives(R, W_BIG), "angular"),
    ("rotation_derivatives_local", lambda: mbkin.rotation_derivatives(R, W_BIG, local=True),
     "angular"),
    ("angular_to_local", lambda: mbkin.angular_to_local(R, W_BIG), "angular"),
    ("angular_to_world", lambda: mbkin.angular_to_world(R, W_BIG), "angular_local"),
    ("vector_derivatives", lambda: mbkin.vector_derivatives(R, W_BIG, V3), "angular"),
    ("from_local", lambda: mbkin.BodyMotion.from_local(V3, R, W_BIG, W_BIG), "angular_local"),
    ("point_motion", lambda: mbkin.point_motion(mbkin.BodyMotion(V3, R, W_BIG, W_BIG), V3),
     "s_local"),
    ("point_motion_s", lambda: mbkin.point_motion(
        mbkin.BodyMotion(V3, mbkin.ep_to_rotation([0.9238795325112867, 0, 0, 0.3826834323650898]),
                         LIN, LIN), [1.7e308, 1.7e308, 0.0]), "s_local"),   # 45 deg about z
    ("point_jacobian_p", lambda: mbkin.point_jacobian(EP, [1e308, 1e308, 1e308], wrt="p"),
     "s_local"),
    ("vector_jacobian_p", lambda: mbkin.vector_jacobian([0.5, 0.5, 0.5, 0.5], [1e308] * 3,
                                                        wrt="p"), "v_local"),
]


@pytest.mark.parametrize("label, call, word", OVERFLOWS, ids=[o[0] for o in OVERFLOWS])
def test_overflowing_result_refused(label, call, word):
    with pytest.raises(InputError, match="overflows") as info:
        call()
    assert word in str(info.value)


def test_large_but_representable_results_pass():
    w = np.full((3, 3), 1e100)   # to jerk, w^3 = 1e300: still a float
    got = mbkin.vector_derivatives(np.eye(3), w, [1.0, 0, 0])
    assert np.all(np.isfinite(got)) and abs(got[0, 1] - 1e100) <= 1e86


def test_axis_near_float_max_normalised_without_overflow():
    # |(1e308, 1e308, 0)| overflows to inf when squared: the axis became zero (a joint that
    # never moves); scaled first, it is the unit diagonal
    m = _undriven()
    m.add_body("other", position=(1.0, 0, 0))
    m.add_revolute("link", V3, (1e308, 1e308, 0.0), "other", V3, (1.0, 1.0, 0.0), name="B")
    assert np.allclose(m.joints["B"].axis_i, [0.5 ** 0.5, 0.5 ** 0.5, 0.0], rtol=0, atol=1e-15)


def test_robot_loop_axis_near_float_max():
    r = mbkin.load_robot("double_pendulum")
    r.add_loop("revolute", "link1", [0, 0, 0], "link2", [0, 0, 0], axis_i=[1e308, 0, 0],
               axis_j=[1.0, 0, 0], name="L")
    assert "L" in r.loops


@pytest.mark.parametrize("motion", [lambda t: 0.0, lambda t, k, x: 0.0, lambda: 0.0],
                         ids=["one_arg", "three_args", "no_arg"])
def test_driver_callable_signature_checked_at_add(motion):
    with pytest.raises(InputError, match="motion") as info:
        _undriven().add_driver("A", motion)
    assert "f(t, k)" in str(info.value)


def test_driver_callable_with_defaults_accepted():
    _undriven().add_driver("A", lambda t, k=0, scale=1.0: scale * (t if k == 0 else float(k == 1)))


@pytest.mark.parametrize("coef, times", [([0.0, 1e308, 1e308], [0.0, 0.5, 1.0]),
                                         ([0.0] * 400 + [1.0], [0.0, 10.0])],
                         ids=["huge_coefficients", "high_degree"])
def test_driver_polynomial_overflow_names_the_driver(coef, times):
    m = _undriven()
    m.add_driver("A", coef)
    with pytest.raises(InputError, match="driver motion") as info:
        mbkin.analyze(m, times)
    assert "'A'" in str(info.value) and "overflows" in str(info.value)


@pytest.mark.parametrize("tol", [0.011, 1.0, 1e300], ids=["above_1e-2", "one", "huge"])
def test_tolerance_upper_bound(tol):
    with pytest.raises(InputError, match="tol"):
        mbkin.assemble(_pendulum(), tol=tol)
    with pytest.raises(InputError, match="tol"):
        mbkin.analyze(_pendulum(), [0.0, 0.1], tol=tol)


def test_max_iter_upper_bound():
    from mbkin.analysis import MAX_ITER_LIMIT
    assert MAX_ITER_LIMIT == 10 ** 4
    with pytest.raises(InputError, match="max_iter"):
        mbkin.assemble(_pendulum(), max_iter=MAX_ITER_LIMIT + 1)


@pytest.mark.parametrize("times", [[0.0, 1e300], [-1e13, 0.0]], ids=["huge", "very_negative"])
def test_times_bounded(times):
    with pytest.raises(InputError, match="times"):
        mbkin.analyze(_pendulum(), times)


@pytest.mark.parametrize("t", [10 ** 400, "0", 1j, float("nan"), np.array([0.0])],
                         ids=["huge_int", "str", "complex", "nan", "array"])
def test_mobility_time_refused(t):
    with pytest.raises(InputError, match="t"):
        mbkin.mobility(_pendulum(), t=t)


def test_empty_mechanism(capfd):
    m = mbkin.Mechanism()
    assert mbkin.assemble(m).shape == (0,)
    assert mbkin.analyze(m, [0.0, 1.0]).x.shape == (2, 0, 4, 6)
    rep = mbkin.mobility(m)
    assert (rep.dof, rep.undriven, rep.gruebler) == (0, 0, 0)
    assert capfd.readouterr().err == ""   # no LAPACK "illegal value" line from a 0 x 0 LU


@pytest.mark.parametrize("n", [np.array([1]), np.array([1, 2]), np.bool_(True), 1.0],
                         ids=["array1", "array2", "np_bool", "float"])
def test_set_num_threads_refuses_non_integers(n):
    with pytest.raises(InputError, match="n"):
        mbkin.set_num_threads(n)


def test_robot_constructor_checks_the_model():
    with pytest.raises(InputError, match="model"):
        mbkin.Robot(None)


def test_return_model_flag_checked():
    with pytest.raises(InputError, match="return_model"):
        mbkin.load_mechanism("fourbar", return_model="yes")


@pytest.mark.parametrize("value, word", [("x" * 5000, "looked up"), ("/", "directory")],
                         ids=["name_too_long", "directory"])
def test_model_path_os_errors(value, word):
    with pytest.raises(MbkinError, match=word):
        mbkin.load_mechanism(value)


def test_robot_name_too_long():
    with pytest.raises(MbkinError):
        mbkin.load_robot("p" * 5000)


@pytest.mark.parametrize("value", ["garbage", "of", "2", "-1"])
def test_mbkin_numba_typo_refused(monkeypatch, value):
    from mbkin import _kernels
    monkeypatch.setenv("MBKIN_NUMBA", value)
    with pytest.raises(InputError, match="MBKIN_NUMBA"):
        _kernels.enabled()


@pytest.mark.parametrize("value, on", [("0", False), ("OFF", False), (" no ", False),
                                       ("1", True), ("yes", True), ("", True)])
def test_mbkin_numba_values(monkeypatch, value, on):
    from mbkin import _kernels
    monkeypatch.setenv("MBKIN_NUMBA", value)
    assert _kernels.enabled() is on


# --- the viewer without a browser (serve=False records the scene) ------------------------------

@pytest.fixture(scope="module")
def recording_viewer():
    from mbkin.viz import Viewer
    with Viewer(serve=False) as v:
        yield v


def _viewer_cases():
    r = mbkin.load_robot("double_pendulum")
    mo = r.motion(r.q0, np.zeros(r.nv) + 0.3)
    traj = r.motion(np.tile(r.q0, (3, 1)), np.full((3, r.nv), 0.3))
    pm, pt = mo.point("link1", V3), traj.point("link1", V3)
    return [
        ("set_camera_nan", lambda v: v.set_camera([np.nan, 0, 0], [1, 1, 1]), "target"),
        ("set_camera_complex", lambda v: v.set_camera([0, 0, 0], [1j, 1, 1]), "position"),
        ("set_camera_same", lambda v: v.set_camera([1, 1, 1], [1, 1, 1]), "position"),
        ("frame_camera_empty", lambda v: v.frame_camera(np.zeros((0, 3))), "points"),
        ("frame_camera_nan", lambda v: v.frame_camera([[np.nan, 0, 0]]), "points"),
        ("show_point_samples_neg", lambda v: v.show_point(pm, samples=-1), "samples"),
        ("show_point_samples_float", lambda v: v.show_point(pm, samples=2.5), "samples"),
        ("show_point_radius_neg", lambda v: v.show_point(pm, radius=-1.0), "radius"),
        ("show_point_radius_nan", lambda v: v.show_point(pm, radius=float("nan")), "radius"),
        ("show_point_index_out", lambda v: v.show_point(pt, index=99), "index"),
        ("show_point_index_float", lambda v: v.show_point(pt, index=1.0), "index"),
        ("show_triad_not_rotation", lambda v: v.show_triad("t", np.zeros((3, 3)), V3), "rotation"),
        ("show_triad_position_nan", lambda v: v.show_triad("t", np.eye(3), [np.nan] * 3),
         "position"),
        ("show_triad_length_neg", lambda v: v.show_triad("t", np.eye(3), V3, length=-1), "length"),
        ("save_html_none", lambda v: v.save_html(None), "path"),
        ("save_html_bytes", lambda v: v.save_html(b"/tmp/x.html"), "path"),
        ("save_html_empty", lambda v: v.save_html(""), "path"),
        ("save_html_directory", lambda v: v.save_html("/tmp"), "path"),
        ("save_html_missing_dir", lambda v: v.save_html("/no/such/dir/x.html"), "path"),
    ]


@pytest.mark.parametrize("label, call, word", _viewer_cases(), ids=[c[0] for c in _viewer_cases()])
def test_viewer_refuses(recording_viewer, label, call, word):
    with pytest.raises(InputError) as info:
        call(recording_viewer)
    assert word in str(info.value), str(info.value)


def test_viewer_animate_fps_refused(recording_viewer):
    r = mbkin.load_robot("double_pendulum")
    recording_viewer.show_robot(r)
    for fps in (0, -1.0, float("nan"), "30"):
        with pytest.raises(InputError, match="fps"):
            recording_viewer.animate(np.tile(r.q0, (3, 1)), fps=fps)


@pytest.mark.parametrize("kw, word", [({"serve": "no"}, "serve"), ({"serve": 0}, "serve"),
                                      ({"serve": False, "title": 3}, "title")],
                         ids=["serve_str", "serve_int", "title_int"])
def test_viewer_constructor_refuses(kw, word):
    from mbkin.viz import Viewer
    with pytest.raises(InputError, match=word):
        Viewer(**kw)


@pytest.mark.parametrize("host", [None, 3, "", "no.such.host.invalid", "8.8.8.8"],
                         ids=["none", "int", "empty", "unresolvable", "not_local"])
def test_server_host_checked_before_starting(host):
    # these used to hang (None: a host named "None") or fail after trying every port
    from mbkin.viz._server import MeshcatServer
    with pytest.raises(InputError, match="host"):
        MeshcatServer(host=host, port=0)


# --- robot motions whose derivatives would overflow (finite inputs, inf results before) --------

@pytest.mark.parametrize("route", ["fast", "general"])
@pytest.mark.parametrize("which", ["q", "v", "a", "jerk", "snap"])
def test_robot_motion_inputs_bounded(route, which):
    r = mbkin.load_robot("double_pendulum")
    args = {"q": r.q0, "v": np.full(r.nv, 0.3), "a": np.full(r.nv, 0.3),
            "jerk": np.full(r.nv, 0.3), "snap": np.full(r.nv, 0.3)}
    args[which] = np.full(args[which].shape, 1e200)
    if route == "general":   # lists take the checked numpy route, arrays the compiled one
        args = {k: v.tolist() for k, v in args.items()}
    with pytest.raises(InputError, match=f"^{which}: expected \\|x\\| <= 1e\\+60"):
        r.motion(**args)


def test_robot_motion_large_inputs_below_the_bound_finite():
    r = mbkin.load_robot("double_pendulum")
    x = np.full(r.nv, 1e59)
    mo = r.motion(np.zeros(r.nq), x, x, x, x)
    assert np.all(np.isfinite(mo.bodies.linear)) and np.all(np.isfinite(mo.bodies.angular))
