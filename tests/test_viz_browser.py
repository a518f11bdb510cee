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
    assert n_actions == len(panda.visual_model.geometryObjects) + 4  # robot meshes + 4 arrows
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
