"""Screenshots of the real viewer for the README, taken in headless Chromium.

    python docs/screenshots.py [OUT_DIR]        # default: docs/

Each view is exported by ``mbkin view ... --animate --html`` (the command users
run), opened from ``file://`` in headless Chromium (Debian's ``chromium`` and
``chromium-driver``, driven by selenium), left to load and play, paused at a
chosen time and captured with the page's legend. The PNGs are written
complete or not at all (a temporary file in the same folder, then os.replace).
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
import tempfile
import time

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
HERE = os.path.dirname(os.path.abspath(__file__))

#: (file stem, `mbkin view` arguments, animation time [s] of the picture)
VIEWS = [
    ("view_robot", ["panda", "--animate"], 0.3),
    ("view_mechanism", ["fourbar", "--animate"], 0.15),
    ("view_parallel", ["delta", "--animate"], 1.2),
]
# a closed-chain robot in joint coordinates (issue 13's MJCF leg), once it is in models/
_LEG = os.path.join(HERE, "..", "models", "cassie_leg.xml")
if os.path.exists(_LEG):
    VIEWS.append(("view_closed_chain", [_LEG, "--animate"], 1.0))


def browser(width=1280, height=760):
    """A headless Chromium session (selenium), with a fresh profile in a temporary folder."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (
        "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
        "--disable-background-networking", f"--user-data-dir={tempfile.mkdtemp(prefix='mbkin-chromium-')}",
        f"--window-size={width},{height}", "--hide-scrollbars",
    ):  # fmt: skip
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_script_timeout(60)
    return driver


def wait_until_ready(driver, timeout=90.0):
    """Wait until the page script reports every object of the scene built in the browser."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if driver.execute_script("return !!(window.mbkinPage && window.mbkinPage.ready);"):
                return
        except Exception:  # the page is still loading
            pass
        time.sleep(0.1)
    raise TimeoutError(f"the scene did not load within {timeout:g} s")


def hold_at(driver, t):
    """Pause the animation at time t [s] (after it has started) and render; a still scene as is."""
    if not driver.execute_script("return !!window.mbkinPage.spec.animation;"):
        driver.execute_script("viewer.render();")
        return
    deadline = time.monotonic() + 30.0
    while not driver.execute_script("return window.mbkinStarted !== undefined;"):
        if time.monotonic() > deadline:
            raise TimeoutError("the animation did not start")
        time.sleep(0.05)
    driver.execute_script(
        "viewer.animator.pause(); viewer.animator.seek(arguments[0]); viewer.render();", float(t)
    )


def write_png(path, png, max_width=800):
    from mbkin._files import atomic_write

    """Write a PNG (bytes), scaled down to `max_width`, atomically; returns its size [bytes]."""
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB")
    if image.width > max_width:
        image = image.resize((max_width, round(image.height * max_width / image.width)), Image.LANCZOS)
    buffer = io.BytesIO()
    image.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(
        buffer, "PNG", optimize=True
    )
    with atomic_write(path, "wb") as f:  # a temporary file beside it, then os.replace
        f.write(buffer.getvalue())
    return len(buffer.getvalue())


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    out = argv[0] if argv else HERE
    driver = browser()
    try:
        with tempfile.TemporaryDirectory(prefix="mbkin-screens-") as scratch:
            for stem, args, t in VIEWS:
                page = os.path.join(scratch, f"{stem}.html")
                subprocess.run([sys.executable, "-m", "mbkin", "view", *args, "--html", page],
                               check=True, stdout=subprocess.DEVNULL)
                driver.get("file://" + page)
                wait_until_ready(driver)
                hold_at(driver, t)
                size = write_png(os.path.join(out, f"{stem}.png"), driver.get_screenshot_as_png())
                print(f"wrote {os.path.join(out, stem)}.png ({size / 1e3:.0f} kB)")
    finally:
        driver.quit()
    return 0


if __name__ == "__main__":
    sys.exit(main())
