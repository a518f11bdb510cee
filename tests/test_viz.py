"""mbkin.viz without a browser: scene content of the offline HTML, the loopback server, the CLI.

The scene is read back from the exported HTML itself (its embedded meshcat
commands, decoded with umsgpack), and compared with Pinocchio placements and
with the input arrays computed here.
"""

import base64
import os
import re
import signal
import socket
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from _net import free_port, listening

import mbkin
from mbkin.cli import main
from mbkin.robot.demo import demo_trajectory
from mbkin.viz import (
    AUTO_LENGTH,
    ORDER_NAMES,
    Viewer,
    rest_configuration,
    scale_words,
    standing,
)
from mbkin.viz._overlays import nice_scale
from mbkin.viz._shapes import frames_along, js_quaternion
from mbkin.viz._window import import_meshcat

mtf = import_meshcat().transformations  # meshcat, without its pyzmq DeprecationWarning
FOURBAR = os.path.join(os.path.dirname(__file__), "..", "models", "fourbar.toml")

# ---------------------------------------------------------------------------- helpers


@pytest.fixture(scope="module")
def panda():
    import example_robot_data as erd

    return erd.load("panda")


def commands(html):
    """The meshcat commands embedded in a static HTML, decoded."""
    blobs = re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def transforms(cmds):
    """{path: 4x4 matrix} of the set_transform commands."""
    return {
        c["path"]: np.array(c["matrix"], dtype=float).reshape(4, 4).T
        for c in cmds
        if c["type"] == "set_transform"
    }


def float32s(packed):
    """A Float32Array packed by meshcat (umsgpack extension type)."""
    return np.frombuffer(getattr(packed, "data", packed), np.float32)


def object_paths(cmds):
    return {c["path"] for c in cmds if c["type"] == "set_object"}


def point_motion(rng, T=None, n=4):
    shape = () if T is None else (T,)
    return mbkin.PointMotion(rng.normal(size=(*shape, 3)), rng.normal(size=(*shape, n, 3)))


# ---------------------------------------------------------------------------- geometry helpers


def test_frames_along_put_the_y_axis_on_the_vector():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(50, 3))
    d[0] = [0.0, 0.0, 0.0]
    d[1] = [3.0, 0.0, 0.0]  # along the helper axis
    d[2] = [0.0, -2.0, 0.0]
    R, length = frames_along(d)
    np.testing.assert_allclose(length, np.linalg.norm(d, axis=-1), rtol=1e-14)
    np.testing.assert_allclose(R @ R.swapaxes(-1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    np.testing.assert_allclose(R[1:, :, 1] * length[1:, None], d[1:], atol=1e-14)


def test_js_quaternion_matches_meshcat_transformations():
    rng = np.random.default_rng(1)
    R = np.stack([mtf.random_rotation_matrix(rng.random(3))[:3, :3] for _ in range(20)])
    ours = js_quaternion(R)  # [x, y, z, w]
    for Ri, q in zip(R, ours, strict=True):
        wxyz = mtf.quaternion_from_matrix(np.block([[Ri, np.zeros((3, 1))], [np.zeros((1, 3)), 1.0]]))
        ref = np.r_[wxyz[1:], wxyz[0]]
        assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-12


def test_rest_configuration_is_mid_range_for_bounded_joints(panda):
    q = rest_configuration(panda.model)
    lo, hi = panda.model.lowerPositionLimit, panda.model.upperPositionLimit
    np.testing.assert_allclose(q, 0.5 * (lo + hi), atol=1e-15)


@pytest.mark.parametrize("move_base", [False, True])
def test_demo_trajectory_derivatives_by_central_differences(move_base):
    # free-flyer humanoid: the trajectory lives on SE(3) x R^n, derivatives in the tangent space
    model = pin.buildSampleModelHumanoidRandom()
    h = 1e-4  # [s]
    t0 = 0.37
    times = t0 + h * np.arange(-2, 3)
    q, (v, a, j, s) = demo_trajectory(model, times, duration=2.0, move_base=move_base)
    # v by the manifold difference of q; each higher order by a central difference of the one below
    v_fd = pin.difference(model, q[1], q[3]) / (2 * h)
    np.testing.assert_allclose(v_fd, v[2], atol=1e-6 * max(1.0, np.abs(v[2]).max()))
    for low, high in ((v, a), (a, j), (j, s)):
        fd = (low[3] - low[1]) / (2 * h)
        np.testing.assert_allclose(fd, high[2], rtol=0, atol=1e-5 * np.abs(high[2]).max())
    # the free-flyer (v[:6]) is still unless asked
    assert bool(np.abs(v[:, :6]).max() > 1e-3) == move_base
    assert bool(np.abs(s[:, :6]).max() == 0.0) != move_base


def test_demo_trajectory_starts_at_q0_loops_and_separates_the_orders(panda):
    D = 2.0  # [s]
    q0 = panda.q0
    times = np.linspace(0.0, D, 201)
    q, derivs = demo_trajectory(panda.model, times, duration=D, q0=q0)
    np.testing.assert_allclose(q[0], q0, atol=1e-15)  # the reference pose is the first frame
    np.testing.assert_allclose(q[-1], q[0], atol=1e-12)  # D-periodic: the loop has no jump
    for d in derivs:
        np.testing.assert_allclose(d[-1], d[0], atol=1e-9 * np.abs(d).max())
    # joints move at different harmonics: velocity and snap of the joints are not parallel
    v, snap = derivs[0], derivs[3]
    cos = np.einsum("ti,ti->t", v, snap) / (np.linalg.norm(v, axis=1) * np.linalg.norm(snap, axis=1))
    assert np.abs(cos).max() < 0.99


def test_demo_trajectory_stays_within_the_limits(panda):
    times = np.linspace(0.0, 2.0, 401)
    for q0 in (None, panda.q0):
        q, _ = demo_trajectory(panda.model, times, duration=2.0, q0=q0)
        assert np.all(q >= panda.model.lowerPositionLimit - 1e-12)
        assert np.all(q <= panda.model.upperPositionLimit + 1e-12)


def test_standing_lifts_only_a_floating_base_and_only_vertically(panda):
    import example_robot_data as erd

    talos = mbkin.load_robot("talos")
    q0 = talos.q0  # half_sitting: base at 1.019 m, soles within a mm of z = 0
    sunk = q0.copy()
    sunk[:3] += [0.3, -0.2, -0.6]  # [m] the base moved and half under the floor
    up = standing(talos, sunk)
    np.testing.assert_allclose(up[3:], q0[3:], atol=0)  # orientation and joints untouched
    np.testing.assert_allclose(up[:2], sunk[:2], atol=0)  # no sideways move
    np.testing.assert_allclose(up[2], standing(talos, q0)[2], atol=1e-12)  # z of the lowest point only
    assert abs(standing(talos, q0)[2] - q0[2]) < 2e-3  # [m] half_sitting already stands
    # a trajectory is lifted by the lift of its first row; a fixed base is left alone
    traj = standing(talos, np.stack([sunk, q0]))
    np.testing.assert_allclose(traj[1, 2] - q0[2], up[2] - sunk[2], atol=1e-12)
    np.testing.assert_array_equal(standing(erd.load("panda"), panda.q0), panda.q0)


# ---------------------------------------------------------------------------- robot scene, HTML export


def test_robot_html_is_self_contained_with_visual_meshes_only(panda, tmp_path):
    with Viewer(serve=False) as viewer:
        assert viewer.url is None
        viewer.show_robot(panda)
        size = viewer.save_html(tmp_path / "panda.html")
    html = (tmp_path / "panda.html").read_text(encoding="utf-8")
    assert size == len(html.encode("utf-8"))
    assert 5e6 < size < 30e6  # panda's visual meshes inlined [bytes]
    # no script or other resource fetched from the network
    assert not re.search(r"<script[^>]*\bsrc=", html)
    assert not re.search(r"https?://(?!www\.w3\.org/)", html)
    cmds = commands(html)
    paths = object_paths(cmds)
    visuals = {f"/meshcat/robot/visuals/{g.name}" for g in panda.visual_model.geometryObjects}
    assert visuals <= paths
    assert not any("/collisions/" in p for p in paths)
    # placements are Pinocchio's at the rest configuration
    q = panda.q0
    data, gdata = panda.model.createData(), panda.visual_model.createData()
    pin.forwardKinematics(panda.model, data, q)
    pin.updateGeometryPlacements(panda.model, data, panda.visual_model, gdata)
    placed = transforms(cmds)
    for g, geom in enumerate(panda.visual_model.geometryObjects):
        M = placed[f"/meshcat/robot/visuals/{geom.name}"]
        np.testing.assert_allclose(M[:3, 3], gdata.oMg[g].translation, atol=1e-12)
        np.testing.assert_allclose(M[:3, :3], gdata.oMg[g].rotation @ np.diag(geom.meshScale), atol=1e-12)


def test_collision_meshes_only_when_asked(panda):
    with Viewer(serve=False) as viewer:
        viewer.show_robot(panda, collision=True)
        paths = object_paths(commands(viewer.static_html()))
    collisions = {f"/meshcat/robot/collisions/{g.name}" for g in panda.collision_model.geometryObjects}
    assert collisions <= paths


def page_spec(cmds):
    """The page spec (the last one sent) of a scene's commands."""
    import json

    props = [c for c in cmds if c["type"] == "set_property" and c["path"] == "/mbkin"]
    return json.loads(props[-1]["value"])


def test_camera_position_and_orbit_target_in_the_page_spec():
    with Viewer(serve=False) as viewer:
        viewer.set_camera([0.1, 0.2, 0.3], [1.1, -0.8, 0.8])
        cmds = commands(viewer.static_html())
    T = transforms(cmds)["/Cameras/default"]
    np.testing.assert_allclose(T, np.eye(4), atol=0)  # the orbit frame stays at the origin
    props = [c for c in cmds if c["type"] == "set_property" and c["path"].endswith("rotated/<object>")]
    # y-up camera frame: world (1.1, -0.8, 0.8) -> (x, z, -y)
    np.testing.assert_allclose(props[-1]["value"], [1.1, 0.8, 0.8], atol=1e-15)
    camera = page_spec(cmds)["camera"]
    np.testing.assert_allclose(camera["target"], [0.1, 0.2, 0.3], atol=0)
    np.testing.assert_allclose(camera["position"], [1.1, -0.8, 0.8], atol=0)


def test_bad_robot_and_configuration_are_refused(panda):
    with Viewer(serve=False) as viewer:
        with pytest.raises(mbkin.InputError, match="robot"):
            viewer.show_robot(object())
        with pytest.raises(mbkin.InputError, match="visual model with geometry"):
            viewer.show_robot(mbkin.Robot.from_model(panda.model))
        with pytest.raises(mbkin.MbkinError, match="show a robot"):
            viewer.display(np.zeros(9))
        viewer.show_robot(panda)
        with pytest.raises(mbkin.InputError, match=r"q: expected shape \(nq,\) with nq=9"):
            viewer.display(np.zeros(7))
        with pytest.raises(mbkin.InputError, match="path: directory"):
            viewer.save_html("/nonexistent-dir-mbkin/x.html")


# ---------------------------------------------------------------------------- overlays


def test_arrows_have_the_lengths_the_scales_imply():
    rng = np.random.default_rng(2)
    pm = point_motion(rng)
    scales = {"velocity": 0.5, "acceleration": 0.1, 3: 0.02}  # snap: automatic
    with Viewer(serve=False) as viewer:
        used = viewer.show_point(pm, "tcp", scales=scales, radius=0.004)
        cmds = commands(viewer.static_html())
    expected = [0.5, 0.1, 0.02, nice_scale(AUTO_LENGTH / np.linalg.norm(pm.derivatives[3]))]
    np.testing.assert_allclose([used[o] for o in ORDER_NAMES], expected, rtol=1e-14)
    placed = transforms(cmds)
    for k, order in enumerate(ORDER_NAMES):
        M = placed[f"/meshcat/overlays/tcp/{order}"]
        # the arrow is drawn along its local +y from 0 to 1: tip - tail == scale * derivative
        np.testing.assert_allclose(M[:3, 3], pm.position, atol=1e-15)
        np.testing.assert_allclose(M[:3, 1], expected[k] * pm.derivatives[k], atol=1e-14)
        np.testing.assert_allclose(np.linalg.norm(M[:3, [0, 2]], axis=0), 1.0, atol=1e-14)
    # the legend of the page names colour and scale in words of each order
    legend = page_spec(cmds)["legend"]["entries"]
    assert [e["order"] for e in legend] == list(ORDER_NAMES)
    assert legend[0]["scale"] == "5 cm per 0.1 m/s" and legend[0]["colour"] == "#2ca02c"
    assert legend[2]["scale"] == "2 cm per 1 m/s³"
    assert legend[1]["nodes"] == [["meshcat", "overlays", "tcp", "acceleration"]]


@pytest.mark.parametrize(
    "order, scale, words",
    [(1, 0.2, "2 cm per 0.1 m/s"), (3, 0.01, "1 cm per 1 m/s³"), (2, 0.469, "4.69 cm per 0.1 m/s²"),
     (4, 5e-5, "5 cm per 1000 m/s⁴"), (4, 2e-7, "2 cm per 10⁵ m/s⁴"), (1, 1.0, "1 cm per 0.01 m/s"),
     (1, 0.0, "not drawn (0 m per 1 m/s)")],
)  # fmt: skip
def test_scale_in_words(order, scale, words):
    assert scale_words(order, scale) == words


def test_nice_scale_is_the_largest_1_2_5_value_below():
    rng = np.random.default_rng(12)
    for s in 10.0 ** rng.uniform(-6, 3, 200):
        n = nice_scale(s)
        assert n <= s * (1 + 1e-12)
        mantissa = n / 10.0 ** np.floor(np.log10(n) + 1e-12)
        assert min(abs(mantissa - m) for m in (1, 2, 5)) < 1e-9
        assert n > 0.4 * s  # the next 1-2-5 value would be above s


def test_path_and_sample_markers_follow_the_trajectory():
    rng = np.random.default_rng(3)
    T = 40
    pm = point_motion(rng, T, n=2)
    with Viewer(serve=False) as viewer:
        viewer.show_point(pm, "p", index=7, samples=5)
        cmds = commands(viewer.static_html())
    objs = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    # the path is a tube (WebGL draws every line 1 px wide): rings of 8 vertices around each sample
    tube = objs["/meshcat/overlays/p/path"]
    assert tube["geometries"][0]["type"] == "BufferGeometry"
    rings = float32s(tube["geometries"][0]["data"]["attributes"]["position"]["array"]).reshape(T, 8, 3)
    np.testing.assert_allclose(rings.mean(axis=1), pm.position, atol=1e-6)
    radius = np.linalg.norm(rings - pm.position[:, None], axis=-1)
    np.testing.assert_allclose(radius, radius[0, 0], atol=1e-6)  # float32 vertices
    assert 1e-3 < radius[0, 0] < 0.05  # [m] seen from a metre away, not a hair
    tangent = np.gradient(pm.position, axis=0)
    across = np.einsum("tsi,ti->ts", rings - pm.position[:, None], tangent)
    assert np.abs(across).max() < 1e-5 * np.abs(tangent).max()  # each ring square to the path
    marks = objs["/meshcat/overlays/p/samples"]
    mpts = float32s(marks["geometries"][0]["data"]["attributes"]["position"]["array"])
    np.testing.assert_allclose(mpts.reshape(-1, 3), pm.position[[0, 10, 20, 29, 39]], atol=1e-6)
    M = transforms(cmds)["/meshcat/overlays/p/acceleration"]
    np.testing.assert_allclose(M[:3, 3], pm.position[7], atol=1e-15)
    norms = np.linalg.norm(pm.derivatives[:, 1], axis=-1)
    typical = max(np.percentile(norms, 75), norms.max() / 3)
    scale = nice_scale(AUTO_LENGTH / typical)
    np.testing.assert_allclose(M[:3, 1], scale * pm.derivatives[7, 1], atol=1e-14)
    # the marker sits on the point
    np.testing.assert_allclose(transforms(cmds)["/meshcat/overlays/p/marker"][:3, 3], pm.position[7], atol=1e-15)
    assert "/meshcat/overlays/p/jerk" not in objs  # order 2 only


def test_bad_overlay_input_is_refused():
    rng = np.random.default_rng(4)
    with Viewer(serve=False) as viewer:
        with pytest.raises(mbkin.InputError, match="scales"):
            viewer.show_point(point_motion(rng), scales={"speed": 1.0})
        with pytest.raises(mbkin.InputError, match="scales"):
            viewer.show_point(point_motion(rng), scales=[-1.0])
        with pytest.raises(mbkin.InputError, match="motion.derivatives"):
            viewer.show_point(_Bad())
        with pytest.raises(mbkin.InputError, match="index"):
            viewer.show_point(point_motion(rng, 5), index=5)


class _Bad:
    position = np.zeros(3)
    derivatives = np.zeros((5, 3))


# ---------------------------------------------------------------------------- animation


def test_robot_animation_tracks_pinocchio_placements(panda):
    rng = np.random.default_rng(5)
    T = 12
    times = np.sort(rng.uniform(0.0, 2.0, T))  # non-uniform on purpose [s]
    q = panda.q0 + 0.2 * rng.normal(size=(T, panda.model.nq))
    pm = point_motion(rng, T)
    with Viewer(serve=False) as viewer:
        viewer.show_robot(panda)
        assert viewer.animate(q, times, fps=25, points={"tcp": pm}, scales=[0.3, 0.1, 0.01, 0.001]) == T
        cmds = commands(viewer.static_html())
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    data, gdata = panda.model.createData(), panda.visual_model.createData()
    g = panda.visual_model.getGeometryId("panda_link7_0")
    clip = clips["/meshcat/robot/visuals/panda_link7_0"]
    tracks = {tr["name"]: tr["keys"] for tr in clip["tracks"]}
    assert clip["fps"] == 25
    np.testing.assert_allclose([k["time"] for k in tracks[".position"]], 25 * (times - times[0]), atol=1e-12)
    for t in range(T):
        pin.forwardKinematics(panda.model, data, q[t])
        pin.updateGeometryPlacements(panda.model, data, panda.visual_model, gdata)
        np.testing.assert_allclose(tracks[".position"][t]["value"], gdata.oMg[g].translation, atol=1e-12)
        x, y, z, w = tracks[".quaternion"][t]["value"]
        R = mtf.quaternion_matrix([w, x, y, z])[:3, :3]
        np.testing.assert_allclose(R, gdata.oMg[g].rotation, atol=1e-12)
    # overlay arrows move along: tip - tail = scale * derivative at every frame
    for k, (order, scale) in enumerate(zip(ORDER_NAMES, [0.3, 0.1, 0.01, 0.001], strict=True)):
        tr = {x["name"]: x["keys"] for x in clips[f"/meshcat/overlays/tcp/{order}"]["tracks"]}
        assert len(tr[".scale"]) == T
        for t in range(T):
            x, y, z, w = tr[".quaternion"][t]["value"]
            axis = mtf.quaternion_matrix([w, x, y, z])[:3, 1] * tr[".scale"][t]["value"][1]
            np.testing.assert_allclose(axis, scale * pm.derivatives[t, k], atol=1e-12)
            np.testing.assert_allclose(tr[".position"][t]["value"], pm.position[t], atol=1e-15)


def test_animation_refuses_bad_times(panda):
    with Viewer(serve=False) as viewer:
        with pytest.raises(mbkin.MbkinError, match="show a robot"):
            viewer.animate(np.zeros((3, 9)))
        viewer.show_robot(panda)
        with pytest.raises(mbkin.InputError, match="times"):
            viewer.animate(np.tile(panda.q0, (3, 1)), [0.0, 0.2, 0.1])
        with pytest.raises(mbkin.InputError, match=r"q: expected shape \(T, nq\)"):
            viewer.animate(panda.q0)


# ---------------------------------------------------------------------------- mechanisms


class _Joint:
    def __init__(self, name, kind, body_i, body_j, point_i, point_j):
        self.name, self.kind, self.body_i, self.body_j = name, kind, body_i, body_j
        self.point_i, self.point_j = np.asarray(point_i, float), np.asarray(point_j, float)


class _DoublePendulum:
    """The read-only interface the viewer uses: body_names, joints (indices, -1 = ground)."""

    body_names = ["upper", "lower"]
    joints = [
        _Joint("hip", "revolute", -1, 0, [0, 0, 1.0], [0, 0, 0.25]),
        _Joint("knee", "spherical", 0, 1, [0, 0, -0.25], [0, 0, 0.2]),
    ]


def _pendulum_q(rng):
    ep = rng.normal(size=(2, 4))
    ep /= np.linalg.norm(ep, axis=-1, keepdims=True)
    return np.concatenate([rng.normal(size=(2, 3)), ep], axis=-1).ravel(), ep


def test_mechanism_bodies_and_joint_markers_are_placed_at_q():
    rng = np.random.default_rng(6)
    q, ep = _pendulum_q(rng)
    with Viewer(serve=False) as viewer:
        viewer.show_mechanism(_DoublePendulum(), q)
        cmds = commands(viewer.static_html())
    placed = transforms(cmds)
    A = mbkin.ep_to_rotation(ep)
    r = q.reshape(2, 7)[:, :3]
    for b, name in enumerate(_DoublePendulum.body_names):
        M = placed[f"/meshcat/mechanism/bodies/{name}"]
        np.testing.assert_allclose(M[:3, :3], A[b], atol=1e-14)
        np.testing.assert_allclose(M[:3, 3], r[b], atol=1e-14)
    expected = {
        "hip/i": [0, 0, 1.0],
        "hip/j": r[0] + A[0] @ [0, 0, 0.25],
        "knee/i": r[0] + A[0] @ [0, 0, -0.25],
        "knee/j": r[1] + A[1] @ [0, 0, 0.2],
    }
    for key, pos in expected.items():
        np.testing.assert_allclose(placed[f"/meshcat/mechanism/joints/{key}"][:3, 3], pos, atol=1e-14)
    # the upper body is a bar between its two joint points (length 0.5 m)
    objs = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    bar = objs["/meshcat/mechanism/bodies/upper/bar0"]["geometries"][0]
    assert bar["type"] == "CylinderGeometry"
    assert abs(bar["height"] - 0.5) < 1e-14


def test_mechanism_animation_and_display():
    rng = np.random.default_rng(7)
    qs = np.stack([_pendulum_q(rng)[0] for _ in range(6)])
    with Viewer(serve=False) as viewer:
        viewer.show_mechanism(_DoublePendulum(), qs[0])
        viewer.display(qs[3])
        assert viewer.animate(qs, fps=10) == 6
        cmds = commands(viewer.static_html())
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    keys = {t["name"]: t["keys"] for t in clips["/meshcat/mechanism/joints/knee/j"]["tracks"]}
    r = qs.reshape(6, 2, 7)[:, 1, :3]
    A = mbkin.ep_to_rotation(qs.reshape(6, 2, 7)[:, 1, 3:])
    np.testing.assert_allclose([k["value"] for k in keys[".position"]], r + A @ [0, 0, 0.2], atol=1e-14)
    np.testing.assert_allclose([k["time"] for k in keys[".position"]], np.arange(6), atol=1e-12)
    with pytest.raises(mbkin.InputError, match=r"q: expected shape \(14,\)"):
        Viewer(serve=False).show_mechanism(_DoublePendulum(), np.zeros(7))


def test_real_mechanism_from_a_model_file():
    m = mbkin.load_mechanism(FOURBAR)
    q = m.q0()
    with Viewer(serve=False) as viewer:
        viewer.show_mechanism(m, q)
        cmds = commands(viewer.static_html())
    placed = transforms(cmds)
    names = list(m.body_names)
    qb = q.reshape(len(names), 7)
    for b, name in enumerate(names):
        np.testing.assert_allclose(placed[f"/meshcat/mechanism/bodies/{name}"][:3, 3], qb[b, :3], atol=1e-14)
    joints = m.joints.values() if isinstance(m.joints, dict) else m.joints
    for j in joints:
        assert f"/meshcat/mechanism/joints/{j.name}/i" in placed


# ---------------------------------------------------------------------------- the server


def test_server_listens_on_loopback_only_and_stops(panda):
    port = free_port()
    viewer = Viewer(port=port)
    try:
        assert viewer.url == f"http://127.0.0.1:{port}/static/"
        zmq_port = int(viewer.server.zmq_url.rsplit(":", 1)[1])
        for p in (port, zmq_port):
            addrs = listening(p)
            assert addrs == ["0100007F"], (p, addrs)  # 127.0.0.1, and no other interface
        viewer.show_robot(panda)  # commands go through the server
        html = viewer.static_html()
        assert {f"/meshcat/robot/visuals/{g.name}" for g in panda.visual_model.geometryObjects} <= object_paths(
            commands(html)
        )
        proc = viewer.server.process
    finally:
        viewer.close()
    assert proc.poll() is not None
    assert listening(port) == []


def test_port_in_use_takes_the_next_free_one():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with Viewer(port=port) as viewer:
            assert viewer.server.port > port
            assert viewer.note == f"port {port} is in use; serving on port {viewer.server.port}"
            assert listening(viewer.server.port) == ["0100007F"]


def test_offline_and_live_scenes_send_the_same_commands(panda):
    rng = np.random.default_rng(8)
    pm = point_motion(rng, 5)

    def scene(viewer):
        viewer.show_robot(panda)
        viewer.animate(np.tile(panda.q0, (5, 1)), points={"p": pm})
        return sorted((c["type"], c["path"]) for c in commands(viewer.static_html()))

    with Viewer(serve=False) as offline:
        a = scene(offline)
    with Viewer(port=free_port()) as live:
        b = scene(live)
    assert a == b
    assert len(a) > 40


# ---------------------------------------------------------------------------- command line


def run_cli(capsys, *argv):
    code = main(["view", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_bad_input_is_one_line_exit_2(capsys, tmp_path):
    cases = [
        (["models/nope.toml"], "does not exist"),
        ([tmp_path / "missing" / "robot.urdf"], "does not exist"),
        (["panda", "--html", tmp_path / "no-such-dir" / "x.html"], "--html: directory"),
        (["panda", "--html", tmp_path / "x.html", "--point", "no_such_frame", 0, 0, 0], "unknown frame"),
        (["panda", "--html", tmp_path / "x.html", "--point", "panda_hand", "a", 0, 0], "--point"),
        (["panda", "--html", tmp_path], f"--html: '{tmp_path}' is a directory"),
        (["panda", "--html", tmp_path / "x.html", "--duration", "inf"], "--duration: expected a finite"),
    ]
    for argv, message in cases:
        code, out, err = run_cli(capsys, *argv)
        assert code == 2, (argv, err)
        assert message in err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_cli_unknown_frame_lists_each_name_once(capsys, tmp_path):
    # in MJCF files a body and its joint share a name: two Pinocchio frames, one name listed
    xml = FOURBAR.replace(".toml", ".xml")
    frames = [f.name for f in mbkin.load_robot(xml).model.frames]
    assert frames.count("crank") == 2
    code, out, err = run_cli(capsys, xml, "--html", tmp_path / "x.html", "--point", "nope", 0, 0, 0)
    assert code == 2
    listed = err.strip().split("frames: ")[1].split(", ")
    assert listed == ["universe", "base", "crank", "coupler", "rocker"]


def test_cli_help_metavars_and_defaults(capsys):
    assert main(["view", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--duration T trajectory duration [s] (default: the model's [analysis] duration; 4 for a robot)" in text
    assert "--point NAME [X Y Z ...]" in text and "--once" in text and "--triads" in text
    assert "--frames N trajectory samples, 2 .. 100000 (default: 61)" in text
    assert "DURATION" not in text and "FRAMES " not in text


def test_cli_writes_html_with_point_and_animation(capsys, tmp_path):
    out_file = tmp_path / "panda.html"
    code, out, err = run_cli(
        capsys, "panda", "--html", out_file, "--point", "panda_hand", 0, 0, 0.1, "--animate", "--frames", 9,
        "--duration", 2,
    )  # fmt: skip
    assert code == 0, err
    assert "wrote" in out
    cmds = commands(out_file.read_text(encoding="utf-8"))
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    tracks = {t["name"]: t["keys"] for t in clips["/meshcat/overlays/panda_hand/velocity"]["tracks"]}
    assert len(tracks[".position"]) == 9
    # the point is 0.1 m along the hand's z axis, on the demonstration trajectory
    import example_robot_data as erd

    robot = erd.load("panda")
    q, _ = demo_trajectory(robot.model, np.linspace(0, 2.0, 9), 2.0, q0=robot.q0)  # from the reference pose
    fid = robot.model.getFrameId("panda_hand")
    for t in (0, 4, 8):
        pin.framesForwardKinematics(robot.model, robot.data, q[t])
        M = robot.data.oMf[fid]
        np.testing.assert_allclose(tracks[".position"][t]["value"], M.act(np.array([0, 0, 0.1])), atol=1e-12)


@pytest.mark.filterwarnings("ignore:.*redundant constraint")
def test_solution_animation_moves_bodies_and_overlays():
    m = mbkin.load_mechanism(FOURBAR)
    times = np.linspace(0.0, 0.5, 6)  # [s]
    sol = mbkin.analyze(m, times, order=4)
    s_local = np.array([0.35, 0.0, 0.0])  # coupler end [m]
    with Viewer(serve=False) as viewer:
        viewer.show_mechanism(m, sol.q[0])
        assert viewer.animate_solution(sol, points={"pin": ("coupler", s_local)}, fps=20) == 6
        cmds = commands(viewer.static_html())
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    b = list(m.body_names).index("coupler")
    qb = sol.q.reshape(6, -1, 7)[:, b]
    expected = qb[:, :3] + mbkin.ep_to_rotation(qb[:, 3:]) @ s_local  # r + A s'
    keys = {t["name"]: t["keys"] for t in clips["/meshcat/overlays/pin/velocity"]["tracks"]}
    np.testing.assert_allclose([k["value"] for k in keys[".position"]], expected, atol=1e-12)
    np.testing.assert_allclose([k["time"] for k in keys[".position"]], 20 * times, atol=1e-12)
    body = {t["name"]: t["keys"] for t in clips["/meshcat/mechanism/bodies/coupler"]["tracks"]}
    np.testing.assert_allclose([k["value"] for k in body[".position"]], qb[:, :3], atol=1e-12)


@pytest.mark.filterwarnings("ignore:.*redundant constraint")
def test_cli_model_file_html(capsys, tmp_path):
    code, out, err = run_cli(capsys, FOURBAR, "--html", tmp_path / "fourbar.html")
    assert code == 0, err
    paths = object_paths(commands((tmp_path / "fourbar.html").read_text(encoding="utf-8")))
    m = mbkin.load_mechanism(FOURBAR)
    assert {f"/meshcat/mechanism/bodies/{n}/origin" for n in m.body_names} <= paths
    code, out, err = run_cli(
        capsys, FOURBAR, "--html", tmp_path / "a.html", "--animate", "--point", "rocker", 0.25, 0, 0,
        "--frames", 5, "--duration", 1.0,
    )  # fmt: skip
    assert code == 0, err
    cmds = commands((tmp_path / "a.html").read_text(encoding="utf-8"))
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    keys = {t["name"]: t["keys"] for t in clips["/meshcat/overlays/rocker/jerk"]["tracks"]}
    sol = mbkin.analyze(m, np.linspace(0.0, 1.0, 5), order=4)
    qb = sol.q.reshape(5, -1, 7)[:, list(m.body_names).index("rocker")]
    expected = qb[:, :3] + mbkin.ep_to_rotation(qb[:, 3:]) @ [0.25, 0, 0]
    np.testing.assert_allclose([k["value"] for k in keys[".position"]], expected, atol=1e-9)
    code, out, err = run_cli(capsys, FOURBAR, "--html", tmp_path / "b.html", "--point", "wheel", 0, 0, 0)
    assert code == 2 and "unknown body 'wheel'" in err


def test_cli_model_redundancy_is_one_note_not_a_raw_warning(capsys, tmp_path):
    # before: the RedundantConstraintWarning with its source line, from assemble and analyze
    import warnings

    from mbkin.errors import RedundantConstraintWarning

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        code, out, err = run_cli(capsys, FOURBAR, "--html", tmp_path / "n.html", "--animate", "--frames", 3)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mbkin view: note: 3 redundant constraint row(s)")
    assert [w for w in rec if issubclass(w.category, RedundantConstraintWarning)] == []


def test_cli_live_prints_url_and_stops_the_server(tmp_path):
    port = free_port()
    proc = subprocess.run(
        [sys.executable, "-m", "mbkin", "view", "panda", "--port", str(port), "--no-wait"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == f"http://127.0.0.1:{port}/static/"
    assert listening(port) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_cli_serves_until_interrupted_then_stops_the_server(sig):
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "mbkin", "view", "panda", "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout.readline().strip() == f"http://127.0.0.1:{port}/static/"
        assert listening(port) == ["0100007F"]
        proc.send_signal(sig)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert listening(port) == []


def test_cli_reports_a_taken_port(capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        code, out, err = run_cli(capsys, "panda", "--port", port, "--no-wait")
    assert code == 0, err
    assert f"port {port} is in use" in err
    assert out.strip().startswith("http://127.0.0.1:")
    assert not out.strip().endswith(f":{port}/static/")


def test_example_writes_html(tmp_path):
    example = os.path.join(os.path.dirname(__file__), "..", "examples", "view_robot_html.py")
    out_file = tmp_path / "example.html"
    proc = subprocess.run([sys.executable, example, str(out_file)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert out_file.stat().st_size > 5e6
    cmds = commands(out_file.read_text(encoding="utf-8"))
    assert any(c["type"] == "set_animation" for c in cmds)


@pytest.mark.parametrize("name", ["fourbar", "fourbar.toml"])
def test_cli_takes_a_shipped_model_by_name(capsys, tmp_path, monkeypatch, name):
    # as `mbkin analyze fourbar` does; from a folder without a models/ of its own
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, name, "--html", tmp_path / "n.html")
    assert code == 0, err
    paths = object_paths(commands((tmp_path / "n.html").read_text(encoding="utf-8")))
    m = mbkin.load_mechanism("fourbar")
    assert {f"/meshcat/mechanism/bodies/{n}/origin" for n in m.body_names} <= paths


# ---------------------------------------------------------------------------- named points, defaults, page


def overlay_track(cmds, path):
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    return {t["name"]: t["keys"] for t in clips[path]["tracks"]}


@pytest.mark.filterwarnings("ignore:.*redundant constraint")
def test_cli_point_takes_a_models_named_point(capsys, tmp_path):
    # as `mbkin analyze fourbar --point coupler_point` does
    code, out, err = run_cli(capsys, "fourbar", "--html", tmp_path / "c.html", "--animate",
                             "--point", "coupler_point", "--frames", 7, "--triads")
    assert code == 0, err
    cmds = commands((tmp_path / "c.html").read_text(encoding="utf-8"))
    m, model = mbkin.load_mechanism("fourbar", return_model=True)
    sol = mbkin.analyze(m, np.linspace(0.0, model.analysis["duration"], 7), order=4)
    qb = sol.q.reshape(7, -1, 7)[:, list(m.body_names).index("coupler")]
    A = mbkin.ep_to_rotation(qb[:, 3:])
    expected = qb[:, :3] + A @ [0.175, 0.1, 0.0]  # coupler_point in the coupler's frame [m]
    keys = overlay_track(cmds, "/meshcat/overlays/coupler_point/marker")
    np.testing.assert_allclose([k["value"] for k in keys[".position"]], expected, atol=1e-9)
    # the stem runs from the coupler's origin to the point
    stem = overlay_track(cmds, "/meshcat/overlays/coupler_point/stem")
    np.testing.assert_allclose([k["value"] for k in stem[".position"]], qb[:, :3], atol=1e-9)
    np.testing.assert_allclose([k["value"][1] for k in stem[".scale"]], np.linalg.norm(expected - qb[:, :3], axis=1),
                               atol=1e-9)  # fmt: skip
    # the triad of the tracked body moves with it
    triad = overlay_track(cmds, "/meshcat/overlays/coupler/triad")
    np.testing.assert_allclose([k["value"] for k in triad[".position"]], qb[:, :3], atol=1e-9)
    # the point is part of the coupler's drawing: a closed triangle B, C, coupler_point
    objs = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    bars = sorted(objs[p]["geometries"][0]["height"] for p in objs if p.startswith("/meshcat/mechanism/bodies/coupler/bar"))
    sides = sorted([0.35, np.hypot(0.175, 0.1), np.hypot(0.175, 0.1)])
    np.testing.assert_allclose(bars, sides, atol=1e-12)
    spec = page_spec(cmds)
    assert spec["title"] == "fourbar" and spec["animation"]["loop"] is True


@pytest.mark.filterwarnings("ignore:.*redundant constraint")
def test_cli_bad_point_name_is_one_line_listing_the_valid_names(capsys, tmp_path):
    code, out, err = run_cli(capsys, "fourbar", "--html", tmp_path / "b.html", "--point", "coupler_pt")
    assert code == 2
    assert err.strip() == (
        "mbkin view: error: --point: unknown point 'coupler_pt'; named points: coupler_point, crank_pin, "
        "rocker_pin; bodies: crank, coupler, rocker"
    )
    code, out, err = run_cli(capsys, "panda", "--html", tmp_path / "b.html", "--point", "a", "b")
    assert code == 2 and err.strip() == "mbkin view: error: --point: expected NAME or FRAME X Y Z, got a b"
    assert not (tmp_path / "b.html").exists()


@pytest.mark.filterwarnings("ignore:.*redundant constraint")
def test_cli_once_plays_once_and_a_robot_frame_name_alone_is_its_origin(capsys, tmp_path):
    code, out, err = run_cli(capsys, "panda", "--html", tmp_path / "o.html", "--animate", "--once",
                             "--point", "panda_hand", "--frames", 5, "--duration", 1)
    assert code == 0, err
    cmds = commands((tmp_path / "o.html").read_text(encoding="utf-8"))
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    assert anim["options"] == {"play": False, "repetitions": 1}  # the page starts it once loaded
    assert page_spec(cmds)["animation"]["loop"] is False
    import example_robot_data as erd

    robot = erd.load("panda")
    q, _ = demo_trajectory(robot.model, np.linspace(0, 1.0, 5), 1.0, q0=robot.q0)
    fid = robot.model.getFrameId("panda_hand")
    keys = overlay_track(cmds, "/meshcat/overlays/panda_hand/marker")
    for t in (0, 2, 4):
        pin.framesForwardKinematics(robot.model, robot.data, q[t])
        np.testing.assert_allclose(keys[".position"][t]["value"], robot.data.oMf[fid].translation, atol=1e-12)


def test_default_robot_point_is_outside_the_end_links_meshes(panda):
    from mbkin.viz import default_point
    from mbkin.viz._robot import VisualCloud

    frame, s_local = default_point(panda, panda.q0)
    assert frame == "panda_link7"
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, panda.q0)
    M = data.oMf[panda.model.getFrameId(frame)]
    point = M.act(s_local)
    # every mesh vertex of the hand and fingers is at least 2 cm from the point, and the point
    # is beyond them along the link's direction (not buried inside the gripper)
    cloud = VisualCloud(panda.model, panda.visual_model).world(panda.q0)
    assert np.linalg.norm(cloud - point, axis=1).min() > 0.015
    joint = panda.model.frames[panda.model.getFrameId(frame)].parentJoint
    gids = [g for g, geom in enumerate(panda.visual_model.geometryObjects) if geom.parentJoint >= joint]
    end = VisualCloud(panda.model, panda.visual_model).world(panda.q0, gids)
    d = (point - M.translation) / np.linalg.norm(point - M.translation)
    assert ((end - M.translation) @ d).max() < (point - M.translation) @ d


@pytest.mark.parametrize("name", ["panda", "talos"])
def test_default_demo_separates_velocity_and_snap_of_the_tracked_point(name):
    # before: one frequency for every joint, and on the panda's first frame v and snap 11 deg apart
    from mbkin.viz import default_point

    robot = mbkin.load_robot(name)
    q0 = standing(robot, robot.q0)
    frame, s_local = default_point(robot, q0)
    times = np.linspace(0.0, 4.0, 41)  # [s]
    q, derivs = demo_trajectory(robot.model, times, 4.0, q0=q0)
    d = robot.motion(q, *derivs).point(frame, s_local).derivatives  # (T, 4, 3)
    cos = np.einsum("ti,ti->t", d[:, 0], d[:, 3]) / np.linalg.norm(d[:, 0], axis=1) / np.linalg.norm(d[:, 3], axis=1)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    assert angle[0] > 45.0 and np.median(angle) > 45.0
    if name == "talos":
        np.testing.assert_allclose(q[:, :7], np.tile(q0[:7], (len(q), 1)), atol=0)  # the base stays still


def test_live_page_carries_the_page_script_and_the_spec():
    import urllib.request

    port = free_port()
    with Viewer(port=port, title="live test") as viewer:
        page = urllib.request.urlopen(viewer.url, timeout=10).read().decode("utf-8")
        assert "window.mbkinPage" in page and "#mbkin-legend" in page
        page = urllib.request.urlopen(viewer.url + "index.html", timeout=10).read().decode("utf-8")
        assert "window.mbkinPage" in page
        rng = np.random.default_rng(9)
        viewer.show_point(point_motion(rng), "p")
        spec = page_spec(commands(viewer.static_html()))
    assert spec["title"] == "live test"
    assert [e["order"] for e in spec["legend"]["entries"]] == list(ORDER_NAMES)


def test_save_html_is_atomic_and_leaves_no_temporary_file(tmp_path, monkeypatch):
    target = tmp_path / "scene.html"
    target.write_text("old", encoding="utf-8")
    with Viewer(serve=False) as viewer:
        viewer.show_point(point_motion(np.random.default_rng(10)), "p")

        def broken(self):
            raise RuntimeError("disk full")

        # a failure while writing leaves the old file whole and no temporary file behind
        monkeypatch.setattr(type(viewer), "static_html", broken)
        with pytest.raises(RuntimeError):
            viewer.save_html(target)
        monkeypatch.undo()
        assert target.read_text(encoding="utf-8") == "old"
        size = viewer.save_html(target)
    assert size == target.stat().st_size and sorted(os.listdir(tmp_path)) == ["scene.html"]


def test_unbounded_floor_is_left_out_of_the_framing():
    # an MJCF floor is a coal Halfspace: its AABB spans +-1.8e308 m and once overflowed the camera
    from mbkin.viz._robot import VisualCloud

    robot = mbkin.load_robot("cassie_leg")
    kinds = {type(g.geometry).__name__ for g in robot.visual_model.geometryObjects}
    assert "Halfspace" in kinds
    pts = VisualCloud(robot.model, robot.visual_model).world(robot.q0)
    assert len(pts) > 100 and np.isfinite(pts).all()
    assert np.abs(pts).max() < 1.5  # [m] the leg (pelvis 1.15 m up), not the floor


@pytest.mark.parametrize("argv,fragment", [
    (["--port", "99999"], "--port"), (["--port", "-1"], "--port"), (["--port", "http"], "--port"),
    (["--frames", "1e11"], "--frames"), (["--frames", "1"], "--frames"),
    (["--duration", "nan"], "--duration"), (["--scale", "1", "1", "inf", "1"], "--scale"),
])
def test_cli_counts_ports_and_numbers_bounded(capsys, argv, fragment):
    code, out, err = run_cli(capsys, "fourbar", "--no-wait", *argv)
    assert code == 2
    assert fragment in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err and out == ""


def test_cli_port_zero_prints_the_port_served(capsys):
    code, out, err = run_cli(capsys, "fourbar", "--port", 0, "--no-wait")
    assert code == 0, err
    url = out.strip().splitlines()[-1]
    port = int(url.rsplit(":", 1)[1].split("/", 1)[0])
    assert url.startswith("http://127.0.0.1:") and 1 <= port <= 65535


def test_server_refuses_a_port_out_of_range():
    from mbkin.viz import MeshcatServer

    for bad in (70000, -5, 7000.5, True):
        with pytest.raises(mbkin.InputError, match="port"):
            MeshcatServer(port=bad)
