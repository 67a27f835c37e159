"""The static HTML export: one self-contained file (meshcat's viewer script and every drawing
command inline, as meshcat's own `static_html` makes it) that opens offline in any browser.

The commands are recorded in-process by `RecordingWindow`, a stand-in for meshcat's ZMQ window
that keeps the scene tree as meshcat's server does, so an export needs no server, no port and
no browser."""

from __future__ import annotations

import html as _html
import json
import tempfile
from pathlib import Path

from .._files import write_atomic
from ._data import ViewData, load
from .draw import DrawSummary, ViewOptions, draw, import_meshcat


class RecordingWindow:
    """Takes the commands a `meshcat.Visualizer` sends and builds the page `static_html` would."""

    def __init__(self):
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.animation = None
        self.web_url = None
        self.server_proc = None

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        if kind == "set_animation":
            self.animation = packed  # played last, once every object it moves exists
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                if path[-1] in parent:
                    del parent[path[-1]]

    def commands(self) -> list[bytes]:
        """The packed commands in the order the page replays them."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def get_scene(self, title: str = "gbe-warp", panel: str = "") -> str:
        meshcat = import_meshcat()
        from meshcat.servers.zmqserver import create_command

        script = Path(meshcat.viewer_assets_path(), "dist", "main.min.js").read_text(encoding="utf-8")
        commands = "".join(create_command(c) for c in self.commands())
        return _PAGE.format(title=_html.escape(title), script=script, commands=commands, panel=panel)

    def close(self) -> None:
        pass


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#gbe-panel {{ position: absolute; left: 8px; top: 8px; padding: 6px 10px; font: 13px sans-serif;
  background: rgba(255,255,255,0.85); border-radius: 4px; color: #222; max-width: 40vw; }}
#gbe-panel input {{ vertical-align: middle; }}
.gbe-swatch {{ display: inline-block; width: 12px; height: 12px; border: 1px solid #555;
  vertical-align: -1px; margin-right: 2px; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{script}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
{panel}
</body>
</html>
"""


def _panel(data: ViewData, summary: DrawSummary) -> str:
    """Title line and, with several slices, a slider that shows one slice's level sets."""
    facts = [data.objective or "?", f"T={data.horizon}", f"{summary.counts.get('rollouts', 0)} rollouts"]
    text = f"<b>{_html.escape(data.name)}</b> &middot; {_html.escape(' · '.join(facts))}"
    labels = list(summary.slice_labels)
    slider = ""
    if len(labels) > 1:
        slider = (
            f'<br>level sets at <input id="gbe-slice" type="range" min="0" max="{len(labels) - 1}" value="0" '
            f'step="1"> <span id="gbe-slice-label">{_html.escape(labels[0])}</span>'
            "<script>(function(){var labels=" + json.dumps(labels) + ";"
            "var s=document.getElementById('gbe-slice'),l=document.getElementById('gbe-slice-label');"
            "s.oninput=function(){for(var i=0;i<labels.length;i++){"
            "viewer.set_property(['meshcat','value',labels[i]],'visible',i==s.value);}"
            "l.textContent=labels[s.value];viewer.set_dirty();};})();</script>"
        )
    keys = "".join(f'<br><span class="gbe-swatch" style="background:#{color:06x}"></span> {_html.escape(what)}'
                   for what, color in summary.legend)
    return f'<div id="gbe-panel">{text}{slider}{keys}</div>'


def render_html(data: ViewData, options: ViewOptions = ViewOptions()) -> tuple[str, DrawSummary]:
    """The page for one result, and what was drawn."""
    meshcat = import_meshcat()
    window = RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    summary = draw(vis, data, options)
    return window.get_scene(title=f"{data.name} - gbe-warp", panel=_panel(data, summary)), summary


def export_html(result_path, html_path, options: ViewOptions = ViewOptions()) -> Path:
    """Write the static HTML view of a result file (atomically); returns its path."""
    page, _ = render_html(load(result_path), options)
    html_path = Path(html_path)
    directory = html_path.parent if str(html_path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    return write_atomic(html_path, lambda f: f.write(page.encode("utf-8")))


BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_browser() -> str | None:
    """A Chromium-family browser on PATH (Debian: `apt-get install chromium`), or None."""
    import shutil

    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def chromium_command(browser: str, page: Path, png: Path, size=(1200, 800), user_data_dir: str = "",
                     budget_ms: int = 3000) -> list[str]:
    """Headless Chromium with software WebGL (SwiftShader through ANGLE); no GPU needed. The
    virtual-time budget lets the page load, replay its commands and play the animation for
    `budget_ms` before the shot."""
    return [
        browser, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
        "--hide-scrollbars", f"--user-data-dir={user_data_dir}", f"--virtual-time-budget={int(budget_ms)}",
        f"--window-size={int(size[0])},{int(size[1])}", f"--screenshot={png}", Path(page).resolve().as_uri(),
    ]


def screenshot(html_path, png_path, size=(1200, 800), budget_ms: int = 3000, timeout_s: float = 120) -> Path:
    """Render a page in headless Chromium and save a PNG; `GbeError` without a browser."""
    import subprocess

    from ..errors import GbeError

    browser = find_browser()
    if browser is None:
        raise GbeError("no Chromium found for the screenshot (Debian: apt-get install -y chromium)")
    png_path = Path(png_path).resolve()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="gbe-chromium-") as profile:
        cmd = chromium_command(browser, Path(html_path), png_path, size, profile, budget_ms)
        try:
            done = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise GbeError(f"{browser} took over {timeout_s:.0f} s to render {html_path}") from None
    if done.returncode != 0 or not png_path.is_file():
        tail = done.stderr.decode("utf-8", "replace").strip().splitlines()[-1:] or ["no output"]
        raise GbeError(f"{browser} could not render {html_path} (exit {done.returncode}): {tail[0]}")
    return png_path
