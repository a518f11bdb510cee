"""Connections a ``meshcat.Visualizer`` sends its commands through.

* :func:`connect` — a meshcat ``ViewerWindow`` on a running server's ZMQ url,
  with a receive timeout so a dead server raises instead of hanging.
* :class:`RecordingWindow` — no server at all: keeps the scene tree exactly as
  meshcat's server does and renders the same self-contained HTML as its
  ``get_scene`` (``static_html()``), so an offline export opens no port.
"""

from __future__ import annotations

import contextlib
import io
import os

from ..errors import MbkinError

__all__ = ["RecordingWindow", "connect", "scene_html", "import_meshcat"]

_TIMEOUT_MS = 30_000

_HTML = """
<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <title>{title}</title> </head>
    <body>
        <div id="meshcat-pane">
        </div>
        <script>
            {mainminjs}
        </script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            {commands}
        </script>
         <style>
            body {{margin: 0; }}
            #meshcat-pane {{
                width: 100vw;
                height: 100vh;
                overflow: hidden;
            }}
        </style>
        <script id="embedded-json"></script>
    </body>
</html>
"""


def import_meshcat():
    """``import meshcat`` without its pyzmq DeprecationWarning (zmq.eventloop.ioloop)."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "zmq.eventloop.ioloop is deprecated", DeprecationWarning)
        import meshcat
        import meshcat.servers.zmqserver  # noqa: F401
    return meshcat


def connect(zmq_url):
    """A meshcat ``ViewerWindow`` connected to the server at `zmq_url` (quietly)."""
    import zmq

    import_meshcat()
    from meshcat.visualizer import ViewerWindow

    with contextlib.redirect_stdout(io.StringIO()):  # it prints the URL
        window = ViewerWindow(zmq_url=zmq_url, start_server=False, server_args=[])
    window.zmq_socket.setsockopt(zmq.RCVTIMEO, _TIMEOUT_MS)
    window.zmq_socket.setsockopt(zmq.LINGER, 0)
    return window


def scene_html(tree, title="MeshCat"):
    """Self-contained HTML of a meshcat ``SceneTree`` (what the server's ``get_scene`` sends)."""
    import_meshcat()
    from meshcat.servers.tree import walk
    from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

    commands = []
    for node in walk(tree):
        if node.object is not None:
            commands.append(create_command(node.object))
        commands.extend(create_command(p) for p in node.properties)
        if node.transform is not None:
            commands.append(create_command(node.transform))
        if node.animation is not None:
            commands.append(create_command(node.animation))
    with open(os.path.join(VIEWER_ROOT, "main.min.js"), encoding="utf-8") as f:
        mainminjs = f.read()
    return _HTML.format(title=title, mainminjs=mainminjs, commands="".join(commands))


class RecordingWindow:
    """Stands in for meshcat's ``ViewerWindow``: records the scene, serves nothing."""

    web_url = None
    zmq_url = None

    def __init__(self):
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command):
        """Apply one meshcat command to the tree, as the server's ``handle_zmq`` does."""
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        lowered = command.lower()
        kind = lowered["type"]
        data = umsgpack.packb(lowered)
        path = [p for p in lowered["path"].split("/") if p]
        if kind == "set_transform":
            find_node(self.tree, path).transform = data
        elif kind == "set_object":
            node = find_node(self.tree, path)
            node.object = data
            node.properties = []
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(data)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = data
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                if path[-1] in parent:
                    del parent[path[-1]]
            else:
                self.tree = SceneTree()
        else:
            raise MbkinError(f"an offline viewer cannot {kind!r}; start it with serve=True")

    def get_scene(self):
        return scene_html(self.tree)

    def close(self):
        pass
