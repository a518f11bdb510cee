"""The shipped model library and the model format.

Every model: loads, assembles, and its analysed time series is consistent with itself
(fourth-order central differences of each level against the next, positions to snap,
for bodies and named points), with the residual below the tolerance along the run.
Malformed files raise MbkinError naming the file, the line/table and the field.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mbkin
from mbkin.analysis import TOLERANCE, RedundantConstraintWarning, analyze
from mbkin.models import available_models, load_mechanism, model_path

MODELS = ["fourbar", "slider_crank", "rssr", "bennett", "stewart", "delta"]
REDUNDANT = {"fourbar": 3, "slider_crank": 3, "bennett": 3}


def test_the_library_is_complete():
    assert set(MODELS) <= set(available_models())
    for name in MODELS:
        assert model_path(name).suffix == ".toml"


def _d(f, h):
    # 4th-order central difference along axis 0; valid on [2:-2]
    return (f[:-4] - 8 * f[1:-3] + 8 * f[3:-1] - f[4:]) / (12 * h)


def _unskew(S):
    return 0.5 * np.stack([S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0],
                           S[..., 1, 0] - S[..., 0, 1]], axis=-1)


def _chain(levels, h, errs, scales):
    """levels (T, n+1, 3): [value, d1, ..., dn]; collect |d/dt level k - level k+1| per k."""
    for k in range(levels.shape[1] - 1):
        fd = _d(levels[:, k], h)
        ref = levels[2:-2, k + 1]
        errs[k] = max(errs.get(k, 0.0), float(np.max(np.abs(fd - ref))))
        scales[k] = max(scales.get(k, 0.0), float(np.max(np.abs(ref))))


_cache = {}


def _solution(name):
    if name not in _cache:
        m, model = load_mechanism(name, return_model=True)
        a = model.analysis
        # half the default duration at twice the resolution: h of 1.25 .. 5 ms
        times = np.linspace(0.0, 0.5 * a["duration"], a["steps"] + 1)
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            sol = analyze(m, times)
        _cache[name] = (m, model, sol, rec)
    return _cache[name]


@pytest.mark.parametrize("name", MODELS)
def test_model_time_series_is_consistent_to_snap(name, kernel):
    m, model, sol, rec = _solution(name)
    h = sol.times[1] - sol.times[0]
    assert sol.residual.max() <= TOLERANCE
    # errors of each derivative level, relative to that level's largest value in the model
    lin, lin_s, ang, ang_s = {}, {}, {}, {}
    for i, b in enumerate(m.body_names):
        bm = sol.body(b)
        _chain(np.concatenate([bm.position[:, None], bm.linear], 1), h, lin, lin_s)
        _chain(bm.angular, h, ang, ang_s)
        # body-frame angular levels: w' = unskew(A^T A_dot), then the w'^(k) chain
        A = bm.rotation
        w_local = _unskew(np.einsum("tji,tjk->tik", A[2:-2], _d(A, h)))
        ang["w"] = max(ang.get("w", 0.0), float(np.max(np.abs(w_local - sol.x[2:-2, i, 0, 3:]))))
        _chain(sol.x[:, i, :, 3:], h, ang, ang_s)
    ang_s["w"] = ang_s[0]
    for p in model.points:
        pm = sol.point(p)
        _chain(np.concatenate([pm.position[:, None], pm.derivatives], 1), h, lin, lin_s)
    rel = {f"lin{k}": lin[k] / lin_s[k] for k in lin} | {f"ang{k}": ang[k] / ang_s[k] for k in ang}
    assert max(rel.values()) < 5e-6, rel


@pytest.mark.parametrize("name", MODELS)
def test_model_redundancy_is_reported_once(name):
    _, _, sol, rec = _solution(name)
    red = [w for w in rec if issubclass(w.category, RedundantConstraintWarning)]
    assert len(sol.redundant) == REDUNDANT.get(name, 0)
    assert len(red) == (1 if name in REDUNDANT else 0)
    if red:
        assert all(r in str(red[0].message) for r in sol.redundant)


def test_delta_platform_translates_and_stewart_legs_follow_their_drivers(kernel):
    m, _, sol, _ = _solution("delta")
    plat = sol.body("platform")
    np.testing.assert_allclose(plat.rotation, np.broadcast_to(np.eye(3), plat.rotation.shape),
                               atol=1e-9)
    np.testing.assert_allclose(plat.angular, 0.0, atol=1e-8)
    m, _, sol, _ = _solution("stewart")
    t = sol.times
    for k in range(6):
        cyl, pis = sol.body(f"cylinder{k + 1}"), sol.body(f"piston{k + 1}")
        # slide of the piston along the cylinder's z axis = 0.04 sin(pi t + k pi/3) [m]
        slide = np.einsum("ti,ti->t", cyl.rotation[:, :, 2], pis.position - cyl.position)
        np.testing.assert_allclose(slide, 0.04 * np.sin(np.pi * t + k * np.pi / 3), atol=1e-10)


# --- malformed files ------------------------------------------------------------------

GOOD = '''name = "pendulum"

[[body]]
name = "link"
position = [0.5, 0.0, 0.0]

[[joint]]
name = "A"
type = "revolute"
body_i = "ground"
point_i = [0.0, 0.0, 0.0]
axis_i = [0.0, 0.0, 1.0]
body_j = "link"
point_j = [-0.5, 0.0, 0.0]
axis_j = [0.0, 0.0, 1.0]

[[driver]]
joint = "A"
polynomial = [0.0, 1.0]

[[point]]
name = "tip"
body = "link"
position = [0.5, 0.0, 0.0]
'''


def _write(tmp_path, text, name="model.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_small_model_file_loads_and_moves(tmp_path):
    m, model = load_mechanism(_write(tmp_path, GOOD), return_model=True)
    assert model.name == "pendulum" and list(model.points) == ["tip"]
    sol = analyze(m, np.linspace(0.0, 1.0, 11))
    tip = sol.point("tip")
    t = sol.times
    np.testing.assert_allclose(tip.position[:, :2], np.stack([np.cos(t), np.sin(t)], 1), atol=1e-10)
    np.testing.assert_allclose(tip.snap[:, :2], np.stack([np.cos(t), np.sin(t)], 1), atol=1e-9)


@pytest.mark.parametrize("old, new, match", [
    ('body_j = "link"', 'body_j = "lnk"', r"model\.toml:13: \[\[joint\]\] #1 'A': field 'body_j': unknown body 'lnk'"),
    ('type = "revolute"', 'type = "hinge"', r"model\.toml:9: \[\[joint\]\] #1 'A': field 'type': unknown joint type 'hinge'"),
    ('axis_i = [0.0, 0.0, 1.0]', 'axis_i = [0.0, 1.0]', r"model\.toml:12: .*field 'axis_i': expected a list of 3 numbers, got 2"),
    ('position = [0.5, 0.0, 0.0]\n\n[[joint]]', 'position = [0.5, 0.0, 0.0, 1.0]\n\n[[joint]]', r"model\.toml:5: \[\[body\]\] #1 'link': field 'position'"),
    ('joint = "A"', 'joint = "B"', r"\[\[driver\]\] #1 'B': field 'joint': unknown joint 'B'"),
    ('body = "link"', 'body = "arm"', r"\[\[point\]\] #1 'tip': field 'body': unknown body 'arm'"),
    ('point_j = [-0.5, 0.0, 0.0]\n', '', r"field 'point_j': missing"),
    ('polynomial = [0.0, 1.0]', 'polynomial = [0.0, 1.0]\nspeed = 2', r"field 'speed': unknown field"),
    ('[[driver]]', '[[driver]\n', r"model\.toml: invalid TOML: .*line 17"),
    ('name = "link"\n', '', r"model\.toml:3: \[\[body\]\] #1: field 'name': expected a non-empty string"),
    ('polynomial = [0.0, 1.0]', 'sine = { amplitude = 1.0 }', r"\[\[driver\]\] #1 'A': field 'sine'"),
])
def test_malformed_model_files_name_file_line_table_and_field(tmp_path, old, new, match):
    assert old in GOOD
    p = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(mbkin.MbkinError, match=match):
        load_mechanism(p)


def test_unknown_joint_type_is_an_unsupported_joint_error(tmp_path):
    p = _write(tmp_path, GOOD.replace('type = "revolute"', 'type = "screw"'))
    with pytest.raises(mbkin.UnsupportedJointError) as ei:
        load_mechanism(p)
    assert ei.value.joint == "A" and ei.value.joint_type == "screw"


def test_missing_model_file_lists_the_shipped_models(tmp_path):
    with pytest.raises(mbkin.MbkinError, match="no such file.*fourbar"):
        load_mechanism(tmp_path / "nope.toml")


def test_mechanism_errors_get_the_file_and_table(tmp_path):
    # a universal joint with parallel axes: the Mechanism refuses it, the loader says where
    text = GOOD.replace('type = "revolute"', 'type = "universal"')
    with pytest.raises(mbkin.MbkinError, match=r"model\.toml:\d+: \[\[joint\]\] #1 'A'.*perpendicular"):
        load_mechanism(_write(tmp_path, text))


# --- MJCF versions through Pinocchio ------------------------------------------------------

MJCF = {"fourbar": ("crank", 2 * np.pi), "slider_crank": ("crank", 2 * np.pi),
        "bennett": ("link1", np.pi)}


@pytest.mark.parametrize("name", sorted(MJCF))
def test_mjcf_version_gives_the_same_motion(name):
    # models/<name>.xml: a Pinocchio tree + <connect> closures, bodies named as in the .toml,
    # closed at qpos = 0 at the .toml's initial poses; driven like the .toml
    robot = mbkin.load_robot(str(model_path(name).with_suffix(".xml")))
    m_xml = robot.mechanism()
    joint, speed = MJCF[name]
    m_xml.add_driver(joint, [0.0, speed])
    m_toml, model = load_mechanism(name, return_model=True)
    assert m_xml.body_names == m_toml.body_names
    times = np.linspace(0.0, 1.0, 26)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RedundantConstraintWarning)
        a, b = analyze(m_xml, times), analyze(m_toml, times)
    assert a.residual.max() <= TOLERANCE
    np.testing.assert_allclose(a.q, b.q, atol=1e-10)
    for k in range(4):
        scale = max(1.0, np.abs(b.x[:, :, k]).max())
        np.testing.assert_allclose(a.x[:, :, k], b.x[:, :, k], atol=1e-9 * scale)
    for p, pt in model.points.items():
        pa, pb = a.point(pt.body, pt.s_local), b.point(p)
        np.testing.assert_allclose(pa.position, pb.position, atol=1e-10)
        np.testing.assert_allclose(pa.snap, pb.snap, atol=1e-9 * max(1.0, np.abs(pb.snap).max()))


def test_every_joint_type_loads_with_its_rows(tmp_path):
    joints = {
        "spherical": "point_i = [0.1, 0.0, 0.0]\npoint_j = [0.0, 0.0, 0.0]",
        "revolute": "point_i = [0.1, 0.0, 0.0]\naxis_i = [0.0, 0.0, 1.0]\n"
                    "point_j = [0.0, 0.0, 0.0]\naxis_j = [0.0, 0.0, 1.0]",
        "universal": "point_i = [0.1, 0.0, 0.0]\naxis_i = [0.0, 0.0, 1.0]\n"
                     "point_j = [0.0, 0.0, 0.0]\naxis_j = [1.0, 0.0, 0.0]",
        "cylindrical": "point_i = [0.1, 0.0, 0.0]\naxis_i = [0.0, 0.0, 1.0]\n"
                       "point_j = [0.0, 0.0, 0.0]\naxis_j = [0.0, 0.0, 1.0]",
        "prismatic": "point_i = [0.1, 0.0, 0.0]\naxis_i = [0.0, 0.0, 1.0]\n"
                     "point_j = [0.0, 0.0, 0.0]\naxis_j = [0.0, 0.0, 1.0]",
        "weld": "point_i = [0.1, 0.0, 0.0]\npoint_j = [0.0, 0.0, 0.0]\n"
                "frame_i = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
        "distance": "point_i = [0.1, 0.0, 0.0]\npoint_j = [0.0, 0.3, 0.0]",   # length: initial
    }
    rows = {"spherical": 3, "revolute": 5, "universal": 4, "cylindrical": 4, "prismatic": 5,
            "weld": 6, "distance": 1}
    text = ""
    for k, (kind, fields) in enumerate(joints.items()):
        text += (f'[[body]]\nname = "b{k}"\nposition = [0.1, 0.0, 0.0]\n'
                 f'rotation = {{ axis = [0.0, 0.0, 1.0], angle_deg = 0.0 }}\n\n')
        text += (f'[[joint]]\nname = "{kind}"\ntype = "{kind}"\nbody_i = "ground"\n'
                 f'body_j = "b{k}"\n{fields}\n\n')
    m = load_mechanism(_write(tmp_path, text))
    names = m.constraint_names()
    for kind, n in rows.items():
        assert sum(1 for s in names if s.startswith(f"{kind}.")) == n
    # every joint holds at the initial poses, the distance at its default length (0.3 m here)
    np.testing.assert_allclose(m.residual(m.q0()), 0.0, atol=1e-14)


def test_a_model_without_bodies_is_refused_naming_the_file(tmp_path):
    for text in ("", 'name = "empty"\n'):
        p = _write(tmp_path, text)
        with pytest.raises(mbkin.MbkinError, match=r"model\.toml: no bodies"):
            load_mechanism(p)


@pytest.mark.parametrize("suffix", [".xml", ".urdf"])
def test_a_robot_file_is_refused_with_the_load_robot_hint(tmp_path, suffix):
    p = model_path("fourbar").with_suffix(".xml")
    if suffix != ".xml":
        p = tmp_path / f"robot{suffix}"
        p.write_text("<robot name='r'/>")
    with pytest.raises(mbkin.MbkinError, match=r"load_robot\(path\)\.mechanism\(\).*add_driver") as ei:
        load_mechanism(p)
    assert "invalid TOML" not in str(ei.value) and str(p) in str(ei.value)


@pytest.mark.parametrize("name", sorted(REDUNDANT))
def test_the_header_comments_count_the_equations_exactly(name):
    # "<n> joint equations on <6 nb> coordinates" (and the total with the driver rows)
    m = load_mechanism(name)
    header = []
    for line in model_path(name).read_text().splitlines():
        if not line.startswith("#"):
            break
        header.append(line.lstrip("# "))
    text = " ".join(header)
    names = m.constraint_names()
    drivers = sum(".driver" in n for n in names)
    assert f"{len(names) - drivers} joint equations on {6 * m.n_bodies} coordinates" in text
    if "with the" in text:
        assert f"{len(names)} with the" in text
