"""A meshcat 0.3.2 server in a subprocess, bound to 127.0.0.1, and the client connected to it.

meshcat 0.3.2 (the newest release) binds its ZeroMQ socket to 127.0.0.1 but its web
server to every interface; :class:`MeshcatServer` therefore starts meshcat's own server
module in a subprocess with the web server bound to 127.0.0.1 (:data:`SERVER_CODE`), and
terminates it on exit.  ``Visualizer.close()`` of 0.3.2 raises ``AttributeError``
(``ViewerWindow`` has no ``close``): :meth:`MeshcatServer.close` closes the ZeroMQ socket
itself.  Each of these is guarded by a test in ``tests/test_replay.py``.

The server process never outlives the process that started it: it is terminated on
exit, on Ctrl-C and on SIGTERM (:meth:`MeshcatServer.wait_for_interrupt` returns on
either), and if its parent dies without cleaning up (SIGKILL) it notices within half a
second and exits by itself.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from typing import Any

import meshcat
import zmq
from meshcat.visualizer import ViewerWindow

from .replay_errors import MeshcatServerError

__all__ = ["SERVER_CODE", "MeshcatServer", "MeshcatServerError"]

#: Python code the server subprocess runs: meshcat 0.3.2's own server module, with
#: tornado's web server bound to 127.0.0.1 (meshcat binds ZeroMQ to 127.0.0.1 already,
#: but calls ``Application.listen(port)``, which would listen on every interface), and a
#: thread that ends the process when its parent (the pid in ``argv[1]``) is gone.
SERVER_CODE = """\
import os
import sys
import threading
import time

import tornado.web

# argv[1]: the process id of the parent; exit as soon as it is gone (even if killed)
_parent = int(sys.argv[1]) if len(sys.argv) > 1 else None


def _watch_parent():
    while os.getppid() == _parent:
        time.sleep(0.5)
    os._exit(0)


if _parent is not None:
    threading.Thread(target=_watch_parent, daemon=True).start()

_listen = tornado.web.Application.listen


def _listen_localhost(self, port, address=None, **kwargs):
    return _listen(self, port, address or "127.0.0.1", **kwargs)


tornado.web.Application.listen = _listen_localhost
from meshcat.servers.zmqserver import main

sys.argv = ["scara-pin-meshcat-server"]
main()
"""


class MeshcatServer:
    """A meshcat 0.3.2 server in a subprocess, bound to 127.0.0.1.

    Use as a context manager; the process is terminated (then killed if it lingers) on
    exit, and at interpreter exit as a last resort.

    Parameters
    ----------
    timeout : float, optional
        Seconds to wait for the server to start, and for each of its answers.

    Examples
    --------
    >>> with MeshcatServer() as server:          # doctest: +SKIP
    ...     vis = server.visualizer()
    ...     html = vis.static_html()
    """

    def __init__(self, timeout: float = 30.0) -> None:
        self.timeout = float(timeout)
        self.proc: subprocess.Popen[bytes] | None = None
        self.zmq_url: str | None = None
        self.web_url: str | None = None
        self._vis: Any = None
        self._stderr: Any = None

    # -------------------------------------------------------------- lifecycle
    def start(self) -> MeshcatServer:
        """Start the server process and read its ZeroMQ and web URLs.

        Returns
        -------
        MeshcatServer
            ``self``.

        Raises
        ------
        MeshcatServerError
            The process could not be started, exited, or did not report its URLs in time.
        """
        if self.proc is not None and self.zmq_url is not None:
            if self.running:
                return self
            raise MeshcatServerError("this meshcat server was closed; start a new one")
        if self.proc is None:
            self.launch()
        try:
            lines = self._read_lines(2, time.monotonic() + self.timeout)
            urls = dict(line.split("=", 1) for line in lines if "=" in line)
            self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
        except MeshcatServerError:
            self.close()
            raise
        except KeyError:
            self.close()
            raise MeshcatServerError(
                f"the meshcat server printed {lines!r}; expected 'zmq_url=...' and "
                "'web_url=...' (is meshcat 0.3.2 installed?)"
            ) from None
        return self

    def launch(self) -> MeshcatServer:
        """Start the server process without waiting for it (:meth:`start` waits).

        The process takes a few tenths of a second to import meshcat and listen; what
        is launched early is ready when :meth:`start` is called later.

        Returns
        -------
        MeshcatServer
            ``self``.

        Raises
        ------
        MeshcatServerError
            The process could not be started, or this server was launched already.
        """
        if self.proc is not None:
            raise MeshcatServerError("this meshcat server was launched already")
        self._stderr = tempfile.TemporaryFile()
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-u", "-c", SERVER_CODE, str(os.getpid())],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=self._stderr,
                start_new_session=True,  # a Ctrl-C in the terminal reaches us, not it
            )
        except OSError as exc:
            self._stderr.close()
            self._stderr = None
            raise MeshcatServerError(f"the meshcat server could not be started: {exc}") from None
        atexit.register(self.close)
        return self

    def _read_lines(self, count: int, deadline: float) -> list[str]:
        assert self.proc is not None and self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        buf = b""
        with selectors.DefaultSelector() as sel:
            sel.register(fd, selectors.EVENT_READ)
            while buf.count(b"\n") < count:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise MeshcatServerError(
                        f"the meshcat server did not start within {self.timeout:g} s"
                        + self._stderr_tail()
                    )
                if not sel.select(remaining):
                    continue
                chunk = os.read(fd, 4096)
                if not chunk:
                    code = self.proc.wait(timeout=self.timeout)
                    raise MeshcatServerError(
                        f"the meshcat server exited with code {code} before it started"
                        + self._stderr_tail()
                    )
                buf += chunk
        return [ln.strip() for ln in buf.decode("utf-8", "replace").splitlines()[:count]]

    def _stderr_tail(self) -> str:
        if self._stderr is None:
            return ""
        try:
            self._stderr.seek(0)
            text = self._stderr.read().decode("utf-8", "replace").strip()
        except (OSError, ValueError):
            return ""
        return f"; its error output ends: {text[-800:]}" if text else ""

    @property
    def running(self) -> bool:
        """True while the server process is alive."""
        return self.proc is not None and self.proc.poll() is None

    @property
    def pid(self) -> int | None:
        """Process id of the server (None before :meth:`start`; kept after :meth:`close`)."""
        return None if self.proc is None else self.proc.pid

    def visualizer(self) -> Any:
        """A ``meshcat.Visualizer`` connected to this server (one per server).

        Returns
        -------
        meshcat.Visualizer
        """
        if self._vis is not None:
            return self._vis
        if not self.running:
            raise MeshcatServerError("the meshcat server is not running; call start() first")
        with contextlib.redirect_stdout(io.StringIO()):  # it prints the URL
            window = ViewerWindow(zmq_url=self.zmq_url, start_server=False, server_args=[])
        ms = max(1, int(self.timeout * 1000))
        for opt, value in ((zmq.RCVTIMEO, ms), (zmq.SNDTIMEO, ms), (zmq.LINGER, 0)):
            window.zmq_socket.setsockopt(opt, value)
        self._vis = meshcat.Visualizer(window=window)
        return self._vis

    @contextlib.contextmanager
    def answering(self) -> Iterator[MeshcatServer]:
        """Context in which a ZeroMQ failure of the connection is a :class:`MeshcatServerError`.

        Yields
        ------
        MeshcatServer
            ``self``.

        Raises
        ------
        MeshcatServerError
            The server did not answer in time (``timeout``) or the connection broke; the
            message quotes the end of the server's error output.
        """
        try:
            yield self
        except zmq.ZMQError as exc:
            raise MeshcatServerError(
                f"the meshcat server stopped answering: {exc}" + self._stderr_tail()
            ) from None

    def wait_for_interrupt(self) -> None:
        """Block until Ctrl-C or SIGTERM (then return); raise if the server process dies first.

        While it waits (in the main thread), SIGTERM stops the wait as Ctrl-C does, so that
        the caller's cleanup -- the ``with`` block's :meth:`close` -- terminates the server
        either way; the previous SIGTERM handler is restored on return.

        Raises
        ------
        MeshcatServerError
            The server exited before Ctrl-C or SIGTERM.
        """
        stopped = threading.Event()
        in_main = threading.current_thread() is threading.main_thread()
        previous: Any = None
        if in_main:
            previous = signal.getsignal(signal.SIGTERM)
            signal.signal(signal.SIGTERM, lambda signum, frame: stopped.set())
        try:
            while self.running and not stopped.is_set():
                time.sleep(0.25)
        except KeyboardInterrupt:
            return
        finally:
            if in_main:
                signal.signal(signal.SIGTERM,
                              signal.SIG_DFL if previous is None else previous)
        if stopped.is_set():
            return
        code = None if self.proc is None else self.proc.returncode
        raise MeshcatServerError(f"the meshcat server exited unexpectedly (exit code {code})")

    def close(self) -> None:
        """Close the connection and terminate the server process (idempotent)."""
        atexit.unregister(self.close)
        if self._vis is not None:
            with contextlib.suppress(Exception):
                self._vis.window.zmq_socket.close(linger=0)
            self._vis = None
        proc = self.proc
        if proc is not None and proc.returncode is None:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=5.0)
        if proc is not None and proc.stdout is not None and not proc.stdout.closed:
            proc.stdout.close()
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None

    def __enter__(self) -> MeshcatServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
