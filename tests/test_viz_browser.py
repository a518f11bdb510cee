"""mbkin.viz in a real browser: Debian's headless Chromium driven through selenium.

One browser session for the module. The exported HTML is opened from a
``file://`` URL (no server, no network); the live viewer from its loopback URL.
What the browser holds is read back through ``window.viewer`` (meshcat's
three.js scene) and compared with Pinocchio and with the input arrays.
"""

import base64
import io
import os
import tempfile
import time

import numpy as np
import pinocchio as pin
import pytest
from _net import free_port, listening

import mbkin
from mbkin.viz import ORDER_NAMES, Viewer

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"

if not (os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER)):
    pytest.skip(
        f"browser tests need Debian's chromium and chromium-driver ({CHROMIUM}, {CHROMEDRIVER}); "
        "they are not installed (apt-get install chromium chromium-driver)",
        allow_module_level=True,
    )

from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402

T_FRAMES = 16
SCALES = (0.3, 0.05, 0.01, 0.002)  # [s]^k per order


@pytest.fixture(scope="module")
def browser():
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="mbkin-chromium-")
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--disable-background-networking",
        f"--user-data-dir={profile}",
        "--window-size=800,600",
    ):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_script_timeout(30)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def panda():
    import example_robot_data as erd

    return erd.load("panda")


@pytest.fixture(scope="module")
def scene(panda, tmp_path_factory):
    """An exported HTML: panda, a static overlay 'tcp' and an animation with a moving overlay."""
    rng = np.random.default_rng(11)
    times = np.linspace(0.0, 1.5, T_FRAMES)  # [s]
    q = panda.q0 + 0.3 * np.sin(np.outer(times, rng.uniform(1, 3, panda.model.nq)))
    tcp = mbkin.PointMotion(rng.normal(size=3) * 0.3, rng.normal(size=(4, 3)))
    moving = mbkin.PointMotion(rng.normal(size=(T_FRAMES, 3)) * 0.3, rng.normal(size=(T_FRAMES, 4, 3)))
    path = tmp_path_factory.mktemp("viz") / "panda.html"
    with Viewer(serve=False) as viewer:
        viewer.show_robot(panda)
        viewer.show_point(tcp, "tcp", scales=SCALES)
        viewer.animate(q, times, points={"moving": moving}, scales=SCALES)
        viewer.save_html(path)
    return {"path": path, "tcp": tcp, "moving": moving, "times": times, "q": q}


_LOADED_JS = """
const names = arguments[0];
const root = viewer.scene_tree.children["meshcat"];
const vis = root && root.children["robot"] && root.children["robot"].children["visuals"];
if (!vis) return 0;
let loaded = 0;
for (const name of names) {
    const node = vis.children[name];
    const obj = node && node.children["<object>"];
    let mesh = false;
    if (obj) obj.object.traverse(o => { if (o.isMesh) mesh = true; });
    if (mesh) loaded += 1;
}
return loaded;
"""

_SEGMENT_JS = """
let node = viewer.scene_tree;
for (const name of arguments[0]) { node = node.children[name]; if (!node) return null; }
const o = node.object;
viewer.scene.updateMatrixWorld(true);
const V = o.position.constructor;
// into the frame of /meshcat (three.js' world is y-up; meshcat's scene is z-up)
const root = viewer.scene_tree.children["meshcat"].object;
const a = root.worldToLocal(o.localToWorld(new V(0, 0, 0)));
const b = root.worldToLocal(o.localToWorld(new V(0, 1, 0)));
return [a.x, a.y, a.z, b.x, b.y, b.z];
"""


def wait_for_meshes(driver, panda, timeout=40.0):
    names = [g.name for g in panda.visual_model.geometryObjects]
    deadline = time.monotonic() + timeout
    loaded = 0
    while time.monotonic() < deadline:
        try:
            loaded = driver.execute_script("return window.viewer ? 1 : 0;") and driver.execute_script(
                _LOADED_JS, names
            )
        except Exception:  # page still loading
            loaded = 0
        if loaded == len(names):
            return
        time.sleep(0.1)
    pytest.fail(f"only {loaded} of {len(names)} panda meshes loaded within {timeout:g} s")


def wait_ready(driver, timeout=90.0):
    """Until the page script has seen every object of the scene built (and started any animation)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            state = driver.execute_script(
                "const s = window.mbkinPage; if (!s || !s.ready) return null;"
                "return [!!s.spec.animation && s.spec.animation.play !== false, window.mbkinStarted !== undefined];"
            )
        except Exception:  # page still loading
            state = None
        if state is not None and (not state[0] or state[1]):
            return
        time.sleep(0.1)
    pytest.fail(f"the page did not report its scene loaded within {timeout:g} s")


def capture(driver):
    from PIL import Image

    url = driver.execute_script("return viewer.capture_image();")
    png = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def segment(driver, *path):
    """World tail and tip (float32 in the browser) of a node's local segment (0,0,0)-(0,1,0)."""
    out = driver.execute_script(_SEGMENT_JS, ["meshcat", *path])
    assert out is not None, f"no node {path} in the browser's scene"
    return np.array(out[:3]), np.array(out[3:])


@pytest.fixture(scope="module")
def opened(browser, scene, panda):
    browser.get(scene["path"].as_uri())
    wait_for_meshes(browser, panda)
    wait_ready(browser)
    browser.execute_script("viewer.animator.pause(); viewer.animator.seek(0);")
    return browser


def test_exported_html_draws_the_robot(opened):
    shown = capture(opened)
    opened.execute_script(
        'viewer.scene_tree.find(["meshcat", "robot"]).set_property("visible", false); viewer.set_dirty();'
    )
    hidden = capture(opened)
    opened.execute_script(
        'viewer.scene_tree.find(["meshcat", "robot"]).set_property("visible", true); viewer.set_dirty();'
    )
    assert shown.shape == hidden.shape and shown.shape[0] * shown.shape[1] > 100_000
    changed = int((np.abs(shown - hidden).sum(axis=-1) > 30).sum())
    assert changed > 3000, f"only {changed} pixels change when the robot is hidden"


def test_overlay_arrows_have_the_scaled_lengths(opened, scene):
    tcp = scene["tcp"]
    for k, order in enumerate(ORDER_NAMES):
        tail, tip = segment(opened, "overlays", "tcp", order)
        np.testing.assert_allclose(tail, tcp.position, atol=1e-6)
        np.testing.assert_allclose(tip - tail, SCALES[k] * tcp.derivatives[k], atol=1e-5)
        has_mesh = opened.execute_script(
            "const n = viewer.scene_tree.find(arguments[0]);"
            "return n.children['shaft'].children['<object>'].object.isMesh"
            " && n.children['head'].children['<object>'].object.isMesh;",
            ["meshcat", "overlays", "tcp", order],
        )
        assert has_mesh is True


def test_animation_has_the_frames_and_moves_the_arrows(opened, scene, panda):
    info = opened.execute_script(
        "const a = viewer.animator;"
        "return [a.actions.length, a.duration,"
        " a.actions.map(x => x._clip.tracks.map(t => t.times.length))];"
    )
    n_actions, duration, lengths = info
    assert n_actions == len(panda.visual_model.geometryObjects) + 5  # robot meshes + 4 arrows + marker
    assert abs(duration - (scene["times"][-1] - scene["times"][0])) < 1e-6
    assert {n for clip in lengths for n in clip} == {T_FRAMES}
    moving, times = scene["moving"], scene["times"]
    for t in (0, 7, T_FRAMES - 1):
        opened.execute_script("viewer.animator.seek(arguments[0]);", float(times[t] - times[0]))
        for k, order in enumerate(ORDER_NAMES):
            tail, tip = segment(opened, "overlays", "moving", order)
            np.testing.assert_allclose(tail, moving.position[t], atol=1e-5)
            np.testing.assert_allclose(tip - tail, SCALES[k] * moving.derivatives[t, k], atol=1e-4)
        # and the robot is where Pinocchio puts it at that sample
        data, gdata = panda.model.createData(), panda.visual_model.createData()
        pin.forwardKinematics(panda.model, data, scene["q"][t])
        pin.updateGeometryPlacements(panda.model, data, panda.visual_model, gdata)
        g = panda.visual_model.getGeometryId("panda_link7_0")
        tail, _ = segment(opened, "robot", "visuals", "panda_link7_0")
        np.testing.assert_allclose(tail, gdata.oMg[g].translation, atol=1e-5)




def test_live_display_moves_a_link_in_the_browser(browser, panda):
    port = free_port()
    with Viewer(port=port) as viewer:
        # served on loopback only
        assert viewer.url == f"http://127.0.0.1:{port}/static/"
        assert listening(port) == ["0100007F"]
        viewer.show_robot(panda, panda.q0)
        browser.get(viewer.url)
        wait_for_meshes(browser, panda)
        g = panda.visual_model.getGeometryId("panda_link7_0")
        data, gdata = panda.model.createData(), panda.visual_model.createData()

        def expected(q):
            pin.forwardKinematics(panda.model, data, q)
            pin.updateGeometryPlacements(panda.model, data, panda.visual_model, gdata)
            return gdata.oMg[g].translation.copy()

        before, _ = segment(browser, "robot", "visuals", "panda_link7_0")
        np.testing.assert_allclose(before, expected(panda.q0), atol=1e-5)
        q2 = panda.q0.copy()
        q2[:4] += [0.8, -0.4, 0.5, 0.6]  # [rad]
        target = expected(q2)
        assert np.linalg.norm(target - before) > 0.1  # [m] a visible move
        viewer.display(q2)
        deadline = time.monotonic() + 10.0
        while True:
            now, _ = segment(browser, "robot", "visuals", "panda_link7_0")
            if np.abs(now - target).max() < 1e-5 or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        np.testing.assert_allclose(now, target, atol=1e-5)
        proc = viewer.server.process
    assert proc.poll() is not None  # the server mbkin started is stopped
    assert listening(port) == []


# ---------------------------------------------------------------------------- what users see


def export(tmp_path_factory, *argv):
    """An HTML page written by the real command, `mbkin view ... --html FILE`."""
    import subprocess
    import sys

    path = tmp_path_factory.mktemp("view") / f"{argv[0]}.html"
    proc = subprocess.run(
        [sys.executable, "-m", "mbkin", "view", *map(str, argv), "--html", str(path)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return path


def open_page(driver, path):
    driver.get(path.as_uri())
    wait_ready(driver)


@pytest.fixture(scope="module")
def panda_page(tmp_path_factory):
    return export(tmp_path_factory, "panda", "--animate")


@pytest.fixture(scope="module")
def fourbar_page(tmp_path_factory):
    return export(tmp_path_factory, "fourbar", "--animate", "--point", "coupler_point")


def test_robot_page_plays_its_animation_and_has_the_robots_name(browser, panda_page):
    open_page(browser, panda_page)
    assert browser.title == "panda"
    # playing, in a loop: the arm moves between two pictures 2 s apart (half the 4 s period)
    browser.execute_script("viewer.animator.pause(); viewer.animator.seek(0);")
    assert_framed(browser, "robot")
    browser.execute_script("viewer.animator.play();")
    state = browser.execute_script(
        "const a = viewer.animator; return [a.playing, a.actions[0].loop, a.actions[0].repetitions, a.duration];"
    )
    assert state[0] is True and state[1] == 2201 and state[2] is None  # THREE.LoopRepeat, Infinity
    assert abs(state[3] - 4.0) < 1e-6  # [s] the trajectory's duration: real speed
    first = capture(browser)
    time.sleep(2.0)
    second = capture(browser)
    changed = int((np.abs(first - second).sum(axis=-1) > 30).sum())
    assert changed > 2000, f"only {changed} pixels changed in 2 s: the animation is not playing"


def test_legend_is_on_screen_with_the_four_orders_and_their_units(browser, fourbar_page):
    from selenium.webdriver.common.by import By

    open_page(browser, fourbar_page)
    assert browser.title == "fourbar"
    legend = browser.find_element(By.ID, "mbkin-legend")
    assert legend.is_displayed()
    rect = legend.rect
    width, height = browser.execute_script("return [window.innerWidth, window.innerHeight];")
    assert 0 <= rect["x"] and rect["x"] + rect["width"] <= width and 0 <= rect["y"] < height
    # on top of the canvas: the element under the legend's centre is the legend
    on_top = browser.execute_script(
        "const r = arguments[0].getBoundingClientRect();"
        "const e = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);"
        "return arguments[0].contains(e);",
        legend,
    )
    assert on_top is True
    entries = legend.find_elements(By.CLASS_NAME, "mbkin-entry")
    texts = [e.text for e in entries]
    assert [t.split()[0] for t in texts] == list(ORDER_NAMES)
    for text, unit in zip(texts, ("m/s", "m/s²", "m/s³", "m/s⁴"), strict=True):
        assert text.endswith(" " + unit) and " cm per " in text, text


_FRAMING_JS = """
viewer.scene.updateMatrixWorld(true);
const THREE = MeshCat.THREE;
const obj = viewer.scene_tree.find(arguments[0]).object;
const lo = [Infinity, Infinity], hi = [-Infinity, -Infinity], v = new THREE.Vector3();
obj.traverse(o => { if (!o.isMesh) return; const a = o.geometry.attributes.position;
  const step = Math.max(1, Math.floor(a.count / 2000));
  for (let i = 0; i < a.count; i += step) { v.fromBufferAttribute(a, i); o.localToWorld(v);
    v.project(viewer.camera);
    lo[0] = Math.min(lo[0], v.x); lo[1] = Math.min(lo[1], v.y);
    hi[0] = Math.max(hi[0], v.x); hi[1] = Math.max(hi[1], v.y); } });
return [lo, hi];
"""


def assert_framed(driver, *path):
    """The drawing's bounding box is inside the picture and fills a good part of it."""
    lo, hi = np.array(driver.execute_script(_FRAMING_JS, ["meshcat", *path]))  # screen x, y in -1..1
    assert lo.min() > -1.0 and hi.max() < 1.0, f"the drawing leaves the picture: {lo}, {hi}"
    span = hi - lo
    assert span.max() > 0.8, f"the drawing fills only {span.round(2).tolist()} of the picture (of 2)"


def _hue_share(image, mask, colour):
    """Share of the masked pixels whose colour is closest (in direction) to `colour`."""
    rgb = np.array([(colour >> 16) & 255, (colour >> 8) & 255, colour & 255], dtype=float)
    px = image[mask].astype(float)
    cos = (px @ rgb) / (np.linalg.norm(px, axis=1) * np.linalg.norm(rgb) + 1e-9)
    return float((cos > 0.97).mean()) if len(px) else 0.0


def test_clicking_an_order_removes_its_arrows_from_the_picture(browser, fourbar_page):
    from selenium.webdriver.common.by import By

    from mbkin.viz import ORDER_COLOURS

    open_page(browser, fourbar_page)
    browser.execute_script("viewer.animator.pause(); viewer.animator.seek(0.1);")
    before = capture(browser)
    entry = browser.find_element(By.CSS_SELECTOR, '.mbkin-entry[data-order="velocity"]')
    entry.click()
    hidden = capture(browser)
    gone = np.abs(before - hidden).sum(axis=-1) > 60
    assert gone.sum() > 150, f"only {gone.sum()} pixels changed when the velocity arrows were hidden"
    # what went away was green (the velocity colour), and nothing green is left where it was
    assert _hue_share(before, gone, ORDER_COLOURS["velocity"][0]) > 0.5
    visible = browser.execute_script(
        "return viewer.scene_tree.find(['meshcat', 'overlays', 'coupler_point', 'velocity']).object.visible;"
    )
    assert visible is False
    assert "mbkin-off" in entry.get_attribute("class")
    entry.click()  # and back
    again = capture(browser)
    assert int((np.abs(before - again).sum(axis=-1) > 60).sum()) < 20


def test_fourbar_camera_looks_along_its_plane_normal(browser, fourbar_page):
    open_page(browser, fourbar_page)
    # world direction of the camera's view (-z of the camera), in the meshcat (z-up) frame
    out = browser.execute_script(
        "viewer.scene.updateMatrixWorld(true);"
        "const root = viewer.scene_tree.children['meshcat'].object, c = viewer.camera;"
        "const V = c.position.constructor;"
        "const p = root.worldToLocal(c.localToWorld(new V(0, 0, 0)));"
        "const f = root.worldToLocal(c.localToWorld(new V(0, 0, -1)));"
        "return [f.x - p.x, f.y - p.y, f.z - p.z, p.x, p.y, p.z];"
    )
    view = np.array(out[:3]) / np.linalg.norm(out[:3])
    angle = np.degrees(np.arccos(min(1.0, abs(view[2]))))  # the four-bar's plane is z = 0
    assert angle < 0.5, f"the camera looks {angle:.1f} deg off the plane's normal"
    # and it looks at the mechanism: the ray from the camera meets z = 0 inside its extent
    eye = np.array(out[3:])
    hit = eye + view * (-eye[2] / view[2])
    assert -0.15 < hit[0] < 0.45 and -0.15 < hit[1] < 0.35, hit


@pytest.mark.parametrize("model", ["delta", "stewart"])
def test_parallel_robots_rods_and_legs_are_in_the_scene(browser, tmp_path_factory, model):
    m = mbkin.load_mechanism(model)
    page = export(tmp_path_factory, model)
    open_page(browser, page)
    joints = list(m.joints.values())
    q = mbkin.analyze(m, np.array([0.0, 0.01]), order=1).q[0]  # the pose shown: the analysis at t = 0
    qb = q.reshape(-1, 7)
    names = list(m.body_names)

    def world(body, s):
        if body == "ground":
            return np.asarray(s, dtype=float)
        b = names.index(body)
        return qb[b, :3] + mbkin.ep_to_rotation(qb[b, 3:]) @ np.asarray(s, dtype=float)

    assert_framed(browser, "mechanism")
    rods = [j for j in joints if j.kind == "distance"]
    if model == "delta":
        assert len(rods) == 6
    for j in rods:  # a rod from ball to ball, as a mesh in the browser
        tail, tip = segment(browser, "mechanism", "rods", j.name)
        np.testing.assert_allclose(tail, world(j.body_i, j.point_i), atol=1e-5)
        np.testing.assert_allclose(tip, world(j.body_j, j.point_j), atol=1e-5)
    for j in joints:
        if j.kind == "spherical":  # Stewart legs: the piston's bar reaches the platform's ball
            piston = j.body_i
            ends = browser.execute_script(
                "viewer.scene.updateMatrixWorld(true);"
                "const n = viewer.scene_tree.find(arguments[0]);"
                "const root = viewer.scene_tree.children['meshcat'].object;"
                "const out = [];"
                "for (const k of Object.keys(n.children)) { if (!k.startsWith('bar')) continue;"
                "  const o = n.children[k].children['<object>'].object; const V = o.position.constructor;"
                "  const h = o.geometry.parameters.height;"
                "  for (const y of [-h / 2, h / 2]) { const w = root.worldToLocal(o.localToWorld(new V(0, y, 0)));"
                "    out.push([w.x, w.y, w.z]); } }"
                "return out;",
                ["meshcat", "mechanism", "bodies", piston],
            )
            # a bar's ends are its cylinder's (0, +-h/2, 0): one is the platform's ball, one the
            # piston's origin (the prismatic joint, in the cylinder's sleeve)
            assert ends, f"{piston} has no bar"
            gaps = [np.linalg.norm(np.array(e) - world(j.body_j, j.point_j)) for e in ends]
            assert min(gaps) < 1e-5
            origin = qb[names.index(piston), :3]
            assert min(np.linalg.norm(np.array(e) - origin) for e in ends) < 1e-5
            sleeve = browser.execute_script(
                "const n = viewer.scene_tree.find(arguments[0]);"
                "return n.children['bar0'].children['<object>'].object.geometry.parameters.height;",
                ["meshcat", "mechanism", "bodies", piston.replace("piston", "cylinder")],
            )
            assert 0.1 < sleeve < 0.6  # [m] the cylinder is drawn, along the leg


def test_talos_stands_on_the_ground_in_its_reference_pose(browser, tmp_path_factory):
    page = export(tmp_path_factory, "talos")
    open_page(browser, page)
    box = browser.execute_script(
        "viewer.scene.updateMatrixWorld(true);"
        "const root = viewer.scene_tree.children['meshcat'].object;"
        "const robot = viewer.scene_tree.find(['meshcat', 'robot']).object;"
        "let low = Infinity, high = -Infinity; const V = robot.position.constructor; const v = new V();"
        "robot.traverse(o => { if (!o.isMesh) return; const a = o.geometry.attributes.position;"
        "  for (let i = 0; i < a.count; i++) { v.fromBufferAttribute(a, i); o.localToWorld(v);"
        "    root.worldToLocal(v); low = Math.min(low, v.z); high = Math.max(high, v.z); } });"
        "return [low, high];"
    )
    low, high = box
    assert abs(low) < 0.01, f"talos's lowest visual point is at z = {low:.3f} m"
    assert 1.5 < high < 1.9  # [m] standing, not crouching or lying
    # and in half_sitting: the loader's reference configuration, the base only lifted
    robot = mbkin.load_robot("talos")
    cmds_q = robot.q0.copy()  # half_sitting
    data, gdata = robot.model.createData(), robot.visual_model.createData()
    pin.forwardKinematics(robot.model, data, cmds_q)
    pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
    g = robot.visual_model.getGeometryId(robot.visual_model.geometryObjects[-1].name)
    name = robot.visual_model.geometryObjects[g].name
    tail, _ = segment(browser, "robot", "visuals", name)
    lift = tail - gdata.oMg[g].translation
    np.testing.assert_allclose(lift[:2], 0.0, atol=1e-5)  # a pure vertical lift of half_sitting
    assert abs(lift[2]) < 0.01  # half_sitting has its soles within a mm of z = 0 already


@pytest.mark.filterwarnings("ignore:.*redundant constraint")
def test_live_viewer_has_the_legend_title_and_plays_in_a_loop(browser):
    from selenium.webdriver.common.by import By

    m = mbkin.load_mechanism("fourbar")
    times = np.linspace(0.0, 1.0, 31)  # [s]
    sol = mbkin.analyze(m, times, order=4)
    with Viewer(port=free_port()) as viewer:
        viewer.show_mechanism(m, sol.q[0], name="fourbar")
        viewer.animate_solution(sol, points={"pin": ("coupler", [0.35, 0.0, 0.0])})
        browser.get(viewer.url)
        wait_ready(browser)
        assert browser.title == "fourbar"
        legend = browser.find_element(By.ID, "mbkin-legend")
        assert legend.is_displayed() and "m/s⁴" in legend.text
        state = browser.execute_script(
            "const a = viewer.animator; return [a.playing, a.actions.length, a.actions[0].repetitions];"
        )
        assert state[0] is True and state[1] > 10 and state[2] is None  # Infinity: loops
        time.sleep(1.3)  # past the 1 s trajectory: still playing, looped
        assert browser.execute_script("return viewer.animator.playing;") is True
