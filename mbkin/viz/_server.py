"""A meshcat server on loopback, in a subprocess mbkin starts and stops.

meshcat 0.3.2's ``meshcat-server`` binds its web port on every interface
(``app.listen(port)`` without an address) although it prints ``127.0.0.1``.
:class:`MeshcatServer` runs meshcat's own ``ZMQWebSocketBridge`` with the web
port bound to ``host`` (default ``127.0.0.1``), takes the next free port when
the asked one is in use, and terminates the process on :meth:`close` (or when
the parent process dies).

Run as ``python -m mbkin.viz._server --host H --port P --zmq-port Z --parent PID``.
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import tempfile
import time

from ..errors import InputError, MbkinError

__all__ = ["MeshcatServer"]

_START_TIMEOUT = 60.0  # [s] (a loaded machine can take 20 s to import meshcat and tornado)


class MeshcatServer:
    """A meshcat web/ZMQ server bound to `host`, owned by this process.

    Parameters
    ----------
    host : str
        Interface of the web and ZMQ ports; ``"127.0.0.1"`` (loopback only)
        unless widened on purpose (``"0.0.0.0"``: every interface).
    port : int
        Web port asked for; the next free one is taken when it is in use.
    zmq_port : int
        First ZMQ port tried.

    Attributes
    ----------
    web_url, zmq_url : str
        Where the browser and the client connect.
    port : int
        The web port actually served; ``port != requested_port`` when the asked
        one was in use (:attr:`note` then says so).
    """

    def __init__(self, host="127.0.0.1", port=7000, zmq_port=6000):
        self.host = check_host(host)
        for name, value in (("port", port), ("zmq_port", zmq_port)):
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 65535:
                raise InputError(f"{name}: expected an integer 0 .. 65535 (0: any free port), "
                                 f"got {value!r}")
        if port == 0:
            port = _free_port(self.host)  # meshcat reports the port it was given: ask the OS first
        self.requested_port = int(port)
        self._log = tempfile.NamedTemporaryFile(
            prefix="mbkin-meshcat-", suffix=".log", delete=False
        )
        args = [
            sys.executable, "-u", "-m", "mbkin.viz._server",
            "--host", self.host, "--port", str(self.requested_port),
            "--zmq-port", str(int(zmq_port)), "--parent", str(os.getpid()),
        ]  # fmt: skip
        self.process = subprocess.Popen(
            args, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True,
        )  # fmt: skip
        atexit.register(self.close)
        try:
            self.zmq_url, self.web_url = self._wait_for_urls()
        except BaseException:
            self.close()
            raise
        self.port = int(self.web_url.rsplit(":", 1)[1].split("/", 1)[0])
        self.note = (
            f"port {self.requested_port} is in use; serving on port {self.port}"
            if self.port != self.requested_port
            else None
        )

    def _read_log(self):
        with open(self._log.name, encoding="utf-8", errors="replace") as f:
            return f.read()

    def _wait_for_urls(self):
        deadline = time.monotonic() + _START_TIMEOUT
        while time.monotonic() < deadline:
            urls = dict(
                line.split("=", 1)
                for line in self._read_log().splitlines()
                if line.startswith(("zmq_url=", "web_url="))
            )
            if "zmq_url" in urls and "web_url" in urls:
                return urls["zmq_url"], urls["web_url"]
            if self.process.poll() is not None:
                tail = self._read_log().strip().splitlines()[-1:] or ["(no output)"]
                raise MbkinError(
                    f"the meshcat server exited with code {self.process.returncode}: {tail[0]}"
                )
            time.sleep(0.02)
        raise MbkinError(f"the meshcat server did not start within {_START_TIMEOUT:g} s")

    @property
    def running(self):
        """True while the server process is alive."""
        return self.process.poll() is None

    def close(self):
        """Terminate the server process (idempotent) and remove its log."""
        proc = getattr(self, "process", None)
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log = getattr(self, "_log", None)
        if log is not None:
            log.close()
            try:
                os.unlink(log.name)
            except OSError:
                pass
            self._log = None
        atexit.unregister(self.close)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        state = "running" if self.running else "stopped"
        return f"<MeshcatServer {self.web_url} ({state})>"


def check_host(host) -> str:
    """`host` if this machine can listen on it (a name that resolves to a local interface);
    else InputError at once (the server would try port after port before giving up)."""
    import socket

    if not isinstance(host, str) or not host:
        raise InputError(f"host: expected an interface name or address (str), e.g. "
                         f"'127.0.0.1', got {host!r}")
    try:
        family, _, _, _, address = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)[0]
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.bind(address)
    except (OSError, UnicodeError) as exc:
        raise InputError(f"host: cannot listen on {host!r} "
                         f"({getattr(exc, 'strerror', None) or exc})") from None
    return host


def _free_port(host: str) -> int:
    """A port the OS has free on `host` now (bound, read, released)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def _main(argv=None):
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=7000)
    parser.add_argument("--zmq-port", type=int, default=6000)
    parser.add_argument("--parent", type=int, default=None)
    args = parser.parse_args(argv)

    import tornado.ioloop
    import tornado.web

    from ._page import with_page_script
    from ._window import import_meshcat

    import_meshcat()
    from meshcat.servers import zmqserver

    # meshcat searches upward from these for a free port
    zmqserver.DEFAULT_FILESERVER_PORT = args.port
    zmqserver.DEFAULT_ZMQ_PORT = args.zmq_port

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        """meshcat's bridge with the web port bound to ``self.host`` only."""

        def make_app(self):
            app = super().make_app()
            listen, host = app.listen, self.host

            def listen_on_host(port, **kwargs):
                kwargs.setdefault("address", host)
                return listen(port, **kwargs)

            app.listen = listen_on_host
            # meshcat's page, with mbkin's title, legend and autoplay script
            app.add_handlers(r".*", [(r"/static/(?:index\.html)?", PageHandler)])
            return app

    class PageHandler(tornado.web.RequestHandler):
        def get(self):
            with open(os.path.join(zmqserver.VIEWER_ROOT, "index.html"), encoding="utf-8") as f:
                page = with_page_script(f.read())
            self.set_header("Content-Type", "text/html; charset=utf-8")
            self.set_header("Cache-Control", "no-store")
            self.write(page)

    bridge = LoopbackBridge(host=args.host)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    sys.stdout.flush()

    if args.parent:
        # stop when the process that started us is gone

        def check_parent():
            try:
                os.kill(args.parent, 0)
            except OSError:
                tornado.ioloop.IOLoop.current().stop()

        tornado.ioloop.PeriodicCallback(check_parent, 1000).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    _main()
