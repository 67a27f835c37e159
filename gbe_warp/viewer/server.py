"""The live viewer: a meshcat server on 127.0.0.1 (never another interface), the scene streamed
into it — shapes and level sets first, then the rollouts one by one, then the animation.

meshcat's `Visualizer.close()` is broken in 0.3.2, so a `LiveViewer` stops its server by
killing the process it started (by that process's id only)."""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import selectors
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..errors import GbeError
from ._data import ViewData, load
from .draw import DrawSummary, ViewOptions, draw, import_meshcat

HOST = "127.0.0.1"
START_TIMEOUT_S = 30.0
_SERVER_SCRIPT = Path(__file__).with_name("_server_main.py")


def _die_with_parent() -> None:
    """In the server child, before exec: Linux sends it SIGKILL when this process dies, however it
    dies (even by SIGKILL), so the server never outlives the viewer that started it."""
    try:
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, 9, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the atexit and signal handlers still stop it
        pass


class ViewerError(GbeError):
    """The live viewer could not start (meshcat's server failed or is missing)."""


class LiveViewer:
    """A running meshcat server and a `Visualizer` connected to it. `url` is the page to open."""

    def __init__(self):
        self._log = tempfile.TemporaryFile()
        env = dict(os.environ)
        env.pop("PYTHONSTARTUP", None)
        self.process = subprocess.Popen(
            [sys.executable, "-u", str(_SERVER_SCRIPT)], stdout=subprocess.PIPE, stderr=self._log,
            stdin=subprocess.DEVNULL, env=env, start_new_session=True, preexec_fn=_die_with_parent,
        )
        _RUNNING.append(self)
        try:
            urls = self._read_urls()
        except BaseException:
            self.stop()
            raise
        zmq_url, self.url = urls["zmq_url"], urls["web_url"]
        if not (zmq_url.startswith(f"tcp://{HOST}:") and self.url.startswith(f"http://{HOST}:")):
            self.stop()
            raise ViewerError(f"the meshcat server did not bind {HOST} (zmq {zmq_url}, web {self.url})")
        meshcat = import_meshcat()
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
            self.vis = meshcat.Visualizer(zmq_url=zmq_url)

    def _read_urls(self) -> dict:
        """The `zmq_url=` and `web_url=` lines the server prints first (raw reads: no buffering
        that could hide the second line from `select`)."""
        deadline = time.monotonic() + START_TIMEOUT_S
        fd = self.process.stdout.fileno()
        text = b""
        with selectors.DefaultSelector() as sel:
            sel.register(fd, selectors.EVENT_READ)
            while time.monotonic() < deadline:
                urls = dict(line.split("=", 1) for line in text.decode("utf-8", "replace").splitlines()
                            if line.startswith(("zmq_url=", "web_url=")))
                if "zmq_url" in urls and "web_url" in urls:
                    return {k: v.strip() for k, v in urls.items()}
                if sel.select(timeout=0.2):
                    chunk = os.read(fd, 4096)
                    text += chunk
                    if chunk:
                        continue
                if self.process.poll() is not None:
                    self._log.seek(0)
                    tail = self._log.read().decode("utf-8", "replace").strip().splitlines()[-1:] or ["no output"]
                    raise ViewerError(f"the meshcat server exited with code {self.process.returncode}: {tail[0]}")
        raise ViewerError(f"the meshcat server did not start within {START_TIMEOUT_S:.0f} s")

    def static_html(self) -> str:
        """The scene as the server holds it, as meshcat's self-contained page."""
        return self.vis.static_html()

    def stop(self) -> None:
        vis = getattr(self, "vis", None)
        if vis is not None:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        if self.process.poll() is None:
            self.process.kill()
        with contextlib.suppress(Exception):
            self.process.wait(timeout=10)
        with contextlib.suppress(Exception):
            self.process.stdout.close()
            self._log.close()
        if self in _RUNNING:
            _RUNNING.remove(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


_RUNNING: list[LiveViewer] = []


@atexit.register
def stop_all() -> None:
    """Stop every live viewer this process started (also run at exit)."""
    for viewer in list(_RUNNING):
        viewer.stop()


def serve(data: ViewData, options: ViewOptions = ViewOptions(), open_browser: bool = False,
          announce=print) -> tuple[LiveViewer, DrawSummary]:
    """Start a live viewer, announce its URL, and stream the result into it."""
    viewer = LiveViewer()
    try:
        announce(f"meshcat viewer: {viewer.url}")
        if open_browser:
            import webbrowser

            webbrowser.open(viewer.url, new=2)
        summary = draw(viewer.vis, data, options)
    except BaseException:
        viewer.stop()
        raise
    return viewer, summary


def view_live(result_path, options: ViewOptions = ViewOptions(), block: bool = True,
              open_browser: bool = False) -> str:
    """Serve a result file; with `block`, keep serving until Ctrl-C. Returns the URL."""
    data = load(result_path)
    viewer, summary = serve(data, options, open_browser)
    if not block:
        return viewer.url
    # meshcat's page has no legend of its own: say here what each colour means.
    for what, color in summary.legend:
        print(f"  #{color:06x}  {what}")
    print("serving on 127.0.0.1 only; press Ctrl-C to stop", flush=True)
    try:
        while viewer.process.poll() is None:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
    return viewer.url
