"""The page around meshcat's canvas: title, on-screen legend, and when the animation starts.

The viewer describes the page in one JSON *page spec* stored in the scene itself
(property ``mbkin_page`` of the node ``/mbkin``), so it travels with the scene to
a live browser (meshcat's server replays it to every new tab) and into an
exported HTML file alike. A short script, inserted into both pages
(:func:`with_page_script`), reads the spec a few times a second and

* sets ``document.title``, and the camera's orbit target (meshcat 0.3.2 has no
  command for it);
* draws the legend as HTML over the canvas: per order its colour, name and
  scale in words ("2 cm per 0.1 m/s"); a click on an entry hides or shows that
  order's arrows in every overlay;
* starts the animation once every object the spec lists has been built in the
  browser (meshes are parsed after the page has loaded), then lets meshcat loop
  it (or play it once) at the trajectory's real speed.

Spec (all keys optional)::

    {"title": str,
     "objects": [[name, ...], ...]       scene paths whose <object> must exist
     "legend": {"heading": str,
                "entries": [{"order", "label", "colour" "#rrggbb", "scale" str,
                             "nodes": [[name, ...], ...]}]},
     "animation": {"id": int, "loop": bool, "play": bool},
     "camera": {"target": [x, y, z], "position": [x, y, z]}}   world frame [m]
"""

from __future__ import annotations

import html as _html
import json
import math

PAGE_NODE = "/mbkin"
PAGE_PROPERTY = "mbkin_page"
UNITS = ("m/s", "m/s²", "m/s³", "m/s⁴")
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _power_of_ten(n: int) -> str:
    return f"{10.0**n:g}" if -3 <= n <= 4 else "10" + str(n).translate(_SUPERSCRIPT)


def scale_words(order: int, scale: float) -> str:
    """An arrow scale in words: "2 cm per 0.1 m/s" for a scale of 0.2 s (order 1).

    Parameters
    ----------
    order : int
        1 (velocity) .. 4 (snap).
    scale : float
        Arrow length per magnitude, [s]^order: the arrow is ``scale * |r^(k)|``
        [m] long.
    """
    unit = UNITS[order - 1]
    if not scale > 0:
        return f"not drawn (0 m per 1 {unit})"
    # a power of ten M of the magnitude whose arrow is 1 .. 10 cm long
    n = math.ceil(math.log10(0.01 / scale) - 1e-9)
    length_cm = 100.0 * scale * 10.0**n
    return f"{length_cm:.3g} cm per {_power_of_ten(n)} {unit}"


def spec_json(spec: dict) -> str:
    return json.dumps(spec, separators=(",", ":"), sort_keys=True)


_STYLE = """
#mbkin-legend {
  position: absolute; left: 12px; top: 12px; z-index: 10;
  background: rgba(255, 255, 255, 0.88); color: #222; border-radius: 6px;
  padding: 8px 12px; font: 14px/1.5 system-ui, "DejaVu Sans", sans-serif;
  box-shadow: 0 1px 4px rgba(0, 0, 0, 0.3); user-select: none; max-width: 40vw;
}
#mbkin-legend .mbkin-heading { font-weight: 600; margin-bottom: 4px; }
#mbkin-legend .mbkin-entry { cursor: pointer; white-space: nowrap; }
#mbkin-legend .mbkin-entry.mbkin-off { opacity: 0.4; text-decoration: line-through; }
#mbkin-legend .mbkin-swatch {
  display: inline-block; width: 22px; height: 6px; border-radius: 3px;
  margin-right: 8px; vertical-align: middle;
}
#mbkin-legend .mbkin-scale { color: #555; margin-left: 6px; }
#mbkin-legend .mbkin-hint { color: #777; font-size: 12px; margin-top: 4px; }
"""

_SCRIPT = """
(function () {
  "use strict";
  var state = {json: null, spec: {}, started: null, waiting: null, since: 0, off: {}};
  function node(path) {
    var n = viewer.scene_tree;
    for (var i = 0; i < path.length; i++) {
      if (!n || !n.children || !(path[i] in n.children)) return null;
      n = n.children[path[i]];
    }
    return n;
  }
  function loaded(spec) {
    return (spec.objects || []).every(function (p) {
      var n = node(p);
      return n !== null && ("<object>" in n.children);
    });
  }
  function applyVisibility() {
    var legend = state.spec.legend;
    if (!legend) return;
    legend.entries.forEach(function (e) {
      e.nodes.forEach(function (p) {
        var n = node(p);
        if (n) n.set_property("visible", !state.off[e.order]);
      });
    });
    viewer.set_dirty();
  }
  function drawLegend() {
    var old = document.getElementById("mbkin-legend");
    if (old) old.remove();
    var legend = state.spec.legend;
    if (!legend || !legend.entries.length) return;
    var box = document.createElement("div");
    box.id = "mbkin-legend";
    var head = document.createElement("div");
    head.className = "mbkin-heading";
    head.textContent = legend.heading || "";
    box.appendChild(head);
    legend.entries.forEach(function (e) {
      var row = document.createElement("div");
      row.className = "mbkin-entry" + (state.off[e.order] ? " mbkin-off" : "");
      row.setAttribute("data-order", e.order);
      row.title = "click: hide or show the " + e.label + " arrows";
      var sw = document.createElement("span");
      sw.className = "mbkin-swatch";
      sw.style.background = e.colour;
      var name = document.createElement("span");
      name.className = "mbkin-name";
      name.textContent = e.label;
      var scale = document.createElement("span");
      scale.className = "mbkin-scale";
      scale.textContent = e.scale;
      row.appendChild(sw); row.appendChild(name);
      row.appendChild(document.createTextNode(" ")); row.appendChild(scale);
      row.addEventListener("click", function () {
        state.off[e.order] = !state.off[e.order];
        row.classList.toggle("mbkin-off", state.off[e.order]);
        applyVisibility();
      });
      box.appendChild(row);
    });
    var hint = document.createElement("div");
    hint.className = "mbkin-hint";
    hint.textContent = "arrow length per magnitude; click an entry to hide or show it";
    box.appendChild(hint);
    document.body.appendChild(box);
  }
  function tick() {
    var n = node(["mbkin"]);
    var json = n && n.object ? n.object.mbkin_page : null;
    if (json && json !== state.json) {
      state.json = json;
      state.spec = JSON.parse(json);
      if (state.spec.title) document.title = state.spec.title;
      var camera = JSON.stringify(state.spec.camera || null);
      if (state.spec.camera && camera !== state.camera) {
        state.camera = camera;
        // meshcat world (x, y, z) is three.js (x, z, -y); /Cameras/default sits at the origin
        var t = state.spec.camera.target, p = state.spec.camera.position;
        viewer.controls.target.set(t[0], t[2], -t[1]);
        viewer.camera.position.set(p[0], p[2], -p[1]);
        viewer.controls.update();
        viewer.set_dirty();
      }
      drawLegend();
      applyVisibility();
    }
    state.ready = state.json !== null && loaded(state.spec);
    var anim = state.spec.animation;
    if (anim && state.waiting !== anim.id) { state.waiting = anim.id; state.since = performance.now(); }
    var ready = anim && (state.ready || performance.now() - state.since > 30000);
    if (ready && anim.play !== false && anim.id !== state.started && viewer.animator.actions.length) {
      state.started = anim.id;
      window.mbkinStarted = performance.now();
      viewer.animator.reset();
      viewer.animator.play();
    }
  }
  window.mbkinPage = state;
  setInterval(tick, 100);
  tick();
})();
"""


def with_page_script(document: str, title: str | None = None) -> str:
    """`document` (a meshcat page) with the page script and style, and `title` in <title>."""
    if title is not None:
        start = document.find("<title>")
        end = document.find("</title>", start)
        if start >= 0 and end > start:
            document = (document[: start + 7] + _html.escape(title) + document[end:])
    extra = f"<style>{_STYLE}</style>\n<script>{_SCRIPT}</script>\n"
    cut = document.rfind("</body>")
    if cut < 0:
        return document + extra
    return document[:cut] + extra + document[cut:]
