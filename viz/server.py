"""A meshcat server that listens on 127.0.0.1 only.

meshcat 0.3.2's bundled server (``meshcat.servers.zmqserver``) calls
``tornado.web.Application.listen(port)`` without an address, so its web port
listens on every interface (0.0.0.0 and ::): anyone on the network could
watch, or drive, the view. ``LoopbackBridge`` forces the address; its ZeroMQ
port is bound to 127.0.0.1 already. ``start_server`` runs it in a child
process (``python -m armlaws.viz.server``), as meshcat does, and waits for its URLs; the child
ends when the process that started it ends, however it ends (``armlaws.core.orphans``).
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import io
import os
import selectors
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

from armlaws.core.errors import ArmlawsError
from armlaws.core.orphans import exit_with_parent
from armlaws.viz.viewer import import_meshcat

LOOPBACK = "127.0.0.1"
DEFAULT_WEB_PORT = 7000  # meshcat's default; the next free one is taken when busy
PORT_ATTEMPTS = 100  # [-] ports tried from DEFAULT_WEB_PORT when none is given


class ViewerUnavailable(ArmlawsError, RuntimeError):
    """The meshcat server could not start or stopped answering."""


# -- the child process -----------------------------------------------------


def _bridge_class():
    import_meshcat()
    from meshcat.servers.zmqserver import ZMQWebSocketBridge  # meshcat only in the server process

    class LoopbackBridge(ZMQWebSocketBridge):
        """meshcat's bridge with the web server bound to 127.0.0.1."""

        def __init__(self, *args, **kwargs):
            try:
                super().__init__(*args, **kwargs)
            except OSError:
                # The ZeroMQ socket is bound before the web port fails: release it
                # so the next attempt can reuse its port.
                if getattr(self, "zmq_stream", None) is not None:
                    self.zmq_stream.close(linger=0)
                raise

        def make_app(self):
            app = super().make_app()
            listen = app.listen

            def listen_on_loopback(port, **kwargs):
                kwargs["address"] = LOOPBACK
                return listen(port, **kwargs)

            app.listen = listen_on_loopback
            return app

    return LoopbackBridge


def _serve(port: int | None) -> None:
    """Run a loopback-only bridge; print ``zmq_url=`` and ``web_url=`` (or ``error=``)."""
    bridge_cls = _bridge_class()
    try:
        if port is None:
            bridge = _first_free(bridge_cls)
        else:
            bridge = bridge_cls(host=LOOPBACK, port=port)
    except OSError as exc:
        where = f"{LOOPBACK}:{port}" if port is not None else f"{LOOPBACK} (ports {_port_range()})"
        print(f"error=cannot serve on {where}: {exc.strerror or exc}", flush=True)
        sys.exit(1)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


def _port_range() -> str:
    return f"{DEFAULT_WEB_PORT}-{DEFAULT_WEB_PORT + PORT_ATTEMPTS - 1}"


def _first_free(bridge_cls):
    last = None
    for port in range(DEFAULT_WEB_PORT, DEFAULT_WEB_PORT + PORT_ATTEMPTS):
        try:
            return bridge_cls(host=LOOPBACK, port=port)
        except OSError as exc:
            last = exc
    raise last


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="meshcat server on 127.0.0.1 only")
    parser.add_argument("--port", type=int, default=None, help="web port (default: first free from 7000)")
    parser.add_argument("--parent-pid", type=int, default=None,
                        help="end when this process (the one that started the server) ends")
    args = parser.parse_args(argv)
    if args.parent_pid is not None:
        exit_with_parent(args.parent_pid)
    _serve(args.port)


# -- the parent side -------------------------------------------------------


@dataclass
class MeshcatServer:
    """A running loopback meshcat server (child process)."""

    process: subprocess.Popen
    zmq_url: str  # e.g. tcp://127.0.0.1:6000
    web_url: str  # e.g. http://127.0.0.1:7000/static/

    def visualizer(self, timeout: float = 10.0):
        """A ``meshcat.Visualizer`` connected to this server.

        Parameters
        ----------
        timeout : float
            [s] a command not answered within this time raises ``ViewerUnavailable``
            instead of blocking forever.
        """
        import zmq  # meshcat's transport, only when a server is used

        meshcat = import_meshcat()
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
            window = meshcat.visualizer.ViewerWindow(self.zmq_url, False, [])
        window.zmq_socket.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
        window.zmq_socket.setsockopt(zmq.LINGER, 0)
        _guard(window)
        return meshcat.Visualizer(window=window)

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _guard(window) -> None:
    """Make a window's ``send`` raise ViewerUnavailable on a ZeroMQ timeout.

    Every ``Visualizer`` view shares its window, so one patch covers them all.
    """
    import zmq  # meshcat's transport, only when a server is used

    send = window.send

    def guarded(command):
        try:
            return send(command)
        except zmq.error.Again:
            raise ViewerUnavailable("the meshcat server stopped answering") from None

    window.send = guarded


def start_server(port: int | None = None, timeout: float = 20.0) -> MeshcatServer:
    """Start a loopback-only meshcat server in a child process.

    Parameters
    ----------
    port : int, optional
        Web port; default: the first free one from 7000.
    timeout : float
        [s] to wait for the server's URLs.

    Raises
    ------
    ViewerUnavailable
        The port is taken, sockets cannot be opened, meshcat is missing, or
        the server did not answer in time; the message says which.
    """
    # --parent-pid: the server ends with this process however it ends (SIGKILL, SIGTERM, SIGHUP:
    # no atexit runs then); it has its own session, so no terminal signal reaches it.
    args = [sys.executable, "-u", "-m", "armlaws.viz.server", "--parent-pid", str(os.getpid())]
    if port is not None:
        if not 0 < int(port) < 65536:
            raise ViewerUnavailable(f"port={port} must be in 1..65535")
        args += ["--port", str(int(port))]
    errors = tempfile.TemporaryFile(mode="w+")
    try:
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=errors,
                                start_new_session=True, env=dict(os.environ))
    except OSError as exc:
        raise ViewerUnavailable(f"cannot start the meshcat server: {exc}") from None
    lines = {}
    deadline = time.monotonic() + timeout
    pending = b""
    fd = proc.stdout.fileno()
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        while "web_url" not in lines:
            left = deadline - time.monotonic()
            if left <= 0 or not sel.select(left):
                _stop(proc)
                raise ViewerUnavailable(f"the meshcat server gave no URL within {timeout:g} s")
            chunk = os.read(fd, 4096)  # unbuffered: a buffered readline would hide lines
            if not chunk:  # exited
                proc.wait()
                raise ViewerUnavailable(_failure(errors, proc.returncode))
            pending += chunk
            *done, pending = pending.split(b"\n")
            for line in done:
                key, _, value = line.decode(errors="replace").strip().partition("=")
                lines[key] = value
                if key == "error":
                    _stop(proc)
                    raise ViewerUnavailable(value)
    errors.close()
    server = MeshcatServer(proc, lines["zmq_url"], lines["web_url"])
    atexit.register(server.close)  # a normal exit stops it at once; a killed parent, within
    # armlaws.core.orphans.POLL_INTERVAL
    return server


def _stop(proc) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait()


def _failure(errors, code) -> str:
    errors.seek(0)
    tail = [ln for ln in errors.read().splitlines() if ln.strip()]
    why = tail[-1] if tail else f"exit status {code}"
    return f"the meshcat server exited before serving: {why}"


if __name__ == "__main__":
    main()
