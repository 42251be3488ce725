"""A meshcat server that listens on 127.0.0.1 only, as a subprocess `Viewer` can talk to.

meshcat 0.3.2's own server (`meshcat.servers.zmqserver`) binds its ZMQ socket to
tcp://127.0.0.1 but starts its web server with tornado's ``app.listen(port)``, which listens on
ALL interfaces (0.0.0.0 and [::]) although the URL it prints says 127.0.0.1. `MeshcatServer`
runs the same bridge with the web server's ``listen`` given ``address="127.0.0.1"``.
"""

from __future__ import annotations

import os
import selectors
import subprocess
import sys
import tempfile
import time
import weakref
from pathlib import Path
from typing import IO
from urllib.parse import urlsplit

from ._validate import positive_scalar
from .errors import ConfigurationError, ViewerError

__all__ = ["HOST", "MeshcatServer", "ViewerError", "check_zmq_url", "probe_server"]

HOST = "127.0.0.1"
"""The only address the meshcat servers started here listen on."""

_LOOPBACK = {"127.0.0.1", "localhost", "::1"}

# meshcat's bridge with its web server bound to HOST; run with ``python -c`` so the server
# process imports neither spacepeg nor pinocchio. It exits when its parent does.
_SERVER_CODE = """
import os, sys
import tornado.ioloop
from meshcat.servers.zmqserver import ZMQWebSocketBridge
HOST = sys.argv[1]
class LoopbackBridge(ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        listen = app.listen
        app.listen = lambda port, **kw: listen(port, address=HOST, **kw)
        return app
bridge = LoopbackBridge(host=HOST)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
sys.stdout = open(os.devnull, "w")
parent = os.getppid()
def watch():
    if os.getppid() != parent:
        os._exit(0)
tornado.ioloop.PeriodicCallback(watch, 500).start()
bridge.run()
"""


def _stop(process: subprocess.Popen, stderr: IO[bytes]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    if process.stdout is not None:
        process.stdout.close()
    stderr.close()


class MeshcatServer:
    """A meshcat server subprocess whose ZMQ socket and web server listen on 127.0.0.1 only.

    Ports are the first free ones from 6000 (ZMQ) and 7000 (web), as in meshcat. The process
    ends with `close`, when this object is garbage-collected, or when its parent exits.

    Attributes:
        process: the server process.
        zmq_url: e.g. ``tcp://127.0.0.1:6000``; web_url: e.g. ``http://127.0.0.1:7000/static/``.
    """

    def __init__(self, *, timeout: float = 30.0) -> None:
        timeout = positive_scalar(timeout, "timeout")
        import meshcat

        env = dict(os.environ)
        site = str(Path(meshcat.__file__).resolve().parents[1])
        env["PYTHONPATH"] = os.pathsep.join(p for p in (site, env.get("PYTHONPATH")) if p)
        # stderr to a file, not a pipe nobody reads (the bridge logs every connection there)
        self._stderr = tempfile.TemporaryFile()
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-c", _SERVER_CODE, HOST],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            env=env,
            start_new_session=True,  # a notebook's Ctrl-C does not reach the server
        )
        self._finalizer = weakref.finalize(self, _stop, self.process, self._stderr)
        try:
            urls = self._read_urls(timeout)
        except BaseException:
            self.close()
            raise
        self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]

    def _read_urls(self, timeout: float) -> dict[str, str]:
        urls: dict[str, str] = {}
        buffer = b""
        deadline = time.monotonic() + timeout
        stdout = self.process.stdout
        assert stdout is not None  # started with stdout=PIPE
        with selectors.DefaultSelector() as sel:
            sel.register(stdout, selectors.EVENT_READ)
            while len(urls) < 2:
                left = deadline - time.monotonic()
                if left <= 0 or not sel.select(left):
                    raise ViewerError(f"the meshcat server printed no URLs within {timeout} s")
                chunk = os.read(stdout.fileno(), 4096)
                if not chunk:
                    code = self.process.wait()
                    self._stderr.seek(0)
                    err = self._stderr.read().decode(errors="replace").strip()[-2000:]
                    raise ViewerError(f"the meshcat server exited with code {code}: {err}")
                buffer += chunk
                *lines, buffer = buffer.split(b"\n")
                for line in lines:
                    key, _, value = line.decode().strip().partition("=")
                    if key in ("zmq_url", "web_url"):
                        urls[key] = value
        return urls

    @property
    def alive(self) -> bool:
        """Whether the server process is running."""
        return self.process.poll() is None

    def close(self) -> None:
        """Stop the server (idempotent)."""
        self._finalizer()

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_zmq_url(zmq_url: str) -> str:
    """A loopback ``tcp://`` URL or an ``ipc://`` one; else ConfigurationError."""
    url = str(zmq_url)
    parts = urlsplit(url)
    if parts.scheme == "ipc":
        return url
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme != "tcp" or parts.hostname not in _LOOPBACK or port is None:
        raise ConfigurationError(
            f"zmq_url = {url!r}; expected a local meshcat server, tcp://127.0.0.1:PORT "
            "(or localhost, [::1]) or ipc://PATH"
        )
    return url


def probe_server(zmq_url: str, timeout: float) -> None:
    """Raise ViewerError unless a meshcat server answers at zmq_url within timeout [s]."""
    import zmq

    sock: zmq.Socket = zmq.Context.instance().socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
    try:
        sock.connect(zmq_url)
        sock.send(b"url")
        sock.recv()
    except zmq.ZMQError as exc:
        raise ViewerError(f"no answer within {timeout} s: {exc}", url=zmq_url) from exc
    finally:
        sock.close()
