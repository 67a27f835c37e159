"""The meshcat viewer: what the HTML export holds, the level-set geometry, the live server's
loopback-only binding, and a headless-Chromium render of the export (skipped only where no
Chromium is installed; CI installs Debian's `chromium`)."""

from __future__ import annotations

import argparse
import ast
import base64
import json
import os
import re
import subprocess
import sys
import urllib.request
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import Box, Grid, Problem, Region, ResultError, Sphere, dynamics, input_grid, objectives
from gbe_warp.errors import GbeError
from gbe_warp.viewer import add_arguments, export_html, run
from gbe_warp.viewer import _data, level_sets
from gbe_warp.viewer.export import find_browser, render_html, screenshot

VIEWER_DIR = Path(gbe.__file__).parent / "viewer"


# --- result files ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def dubins_result(tmp_path_factory) -> Path:
    """A small Dubins min-time solve: 3 circles (one moving), a target square, 3 starts."""
    problem = Problem(
        grid=Grid(lower=(0, 0, 0), upper=(1, 1, 2 * np.pi), points=(12, 12, 12), periodic=(False, False, True)),
        inputs=input_grid([-0.7], [0.7], [5]),
        dynamics=dynamics.dubins(speed=0.08, wheelbase=1 / 6),
        objective=objectives.min_time(),
        horizon=30,
        obstacles=Region(spheres=(Sphere((0.5, 0.5), 0.15), Sphere((0.25, 0.75), 0.08),
                                  Sphere((0.75, 0.3), 0.1, velocity=(-0.004, 0.002)))),
        target=Region(boxes=(Box((0.75, 0.75), (0.98, 0.98)),)),
        starts=((0.1, 0.1, 0.0), (0.1, 0.5, 1.0), (0.5, 0.1, 1.57)),
        name="tiny-dubins",
    )
    path = tmp_path_factory.mktemp("viewer") / "dubins.npz"
    gbe.solve(problem, device="cpu").save(path)
    return path


@pytest.fixture(scope="module")
def point_mass_result(tmp_path_factory) -> Path:
    """A small 3-D point mass: 2 spheres, a target cube, 2 starts."""
    problem = Problem(
        grid=Grid(lower=(-1, -1, -1), upper=(1, 1, 1), points=(11, 11, 11)),
        inputs=input_grid([-0.2] * 3, [0.2] * 3, [3] * 3),
        dynamics=dynamics.integrator(3),
        objective=objectives.min_time(),
        horizon=20,
        obstacles=Region(spheres=(Sphere((0, 0, 0), 0.35), Sphere((0.5, -0.5, 0.3), 0.2))),
        target=Region(boxes=(Box((0.6, 0.6, 0.6), (1.0, 1.0, 1.0)),)),
        starts=((-0.8, -0.8, -0.8), (-0.8, 0.8, 0.0)),
        name="tiny-point-mass",
    )
    path = tmp_path_factory.mktemp("viewer") / "point_mass.npz"
    gbe.solve(problem, device="cpu").save(path)
    return path


@pytest.fixture(scope="module")
def invariant_result(tmp_path_factory) -> Path:
    """A hand-written result file (plain NumPy, the documented keys): a "max" problem on a 2-D
    grid with a keep-in disc and +inf outside the feasible set."""
    x = np.linspace(-1, 1, 31)
    X, Y = np.meshgrid(x, x, indexing="ij")
    value = (X**2 + Y**2 - 0.6**2).astype(np.float32)
    value[X**2 + Y**2 > 0.8**2] = np.inf
    n = 2
    keep_in = np.zeros((1, 3 * n + 1), np.float32)
    keep_in[0, 2 * n : 3 * n] = 1
    keep_in[0, -1] = 0.8
    path = tmp_path_factory.mktemp("viewer") / "invariant.npz"
    np.savez(
        path, value=value, lower=np.array([-1.0, -1.0]), upper=np.array([1.0, 1.0]), points=np.array([31, 31]),
        periodic=np.array([False, False]), horizon=np.array(10), keep_in_spheres=keep_in,
        obstacle_spheres=np.zeros((0, 3 * n + 1), np.float32),
        rollout_0_states=np.array([[0.3, 0.2], [0.25, 0.1], [0.2, 0.0]]), rollout_0_inputs=np.zeros((2, 2)),
        rollout_0_status=np.array(0), meta=np.asarray(json.dumps({"name": "synthetic", "objective": "max"})),
    )
    return path


# --- reading the export back ----------------------------------------------------------------

def html_commands(page: str) -> list[dict]:
    """The meshcat commands embedded in an exported page, decoded."""
    import umsgpack

    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def objects(commands: list[dict]) -> dict[str, tuple[str, str]]:
    """path -> (three.js object type, geometry type) of every set_object."""
    out = {}
    for c in commands:
        if c["type"] == "set_object":
            obj = c["object"]
            geometry = obj["geometries"][0]["type"] if obj.get("geometries") else ""
            out[c["path"]] = (obj["object"]["type"], geometry)
    return out


def under(found: dict, prefix: str, kind: str | None = None) -> list[str]:
    return sorted(p for p, (obj, geo) in found.items() if p.startswith(prefix) and (kind is None or geo == kind))


# --- tests ----------------------------------------------------------------------------------

def test_viewer_modules_never_import_the_engine():
    """Statically: no viewer module imports warp, the kernels, the solver or the rollout."""
    banned = ("warp", "gbe_warp.kernels", "gbe_warp.solver", "gbe_warp.rollout", "gbe_warp._warp")
    relative_banned = ("kernels", "solver", "rollout", "_warp", "solution")
    for path in VIEWER_DIR.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level >= 2 and (node.module or "").split(".")[0] in relative_banned:
                    pytest.fail(f"{path.name} imports ..{node.module}")
                names = [node.module or ""]
            else:
                continue
            for name in names:
                assert not name.startswith(banned), f"{path.name} imports {name}"


def test_exporting_loads_no_engine_module(point_mass_result, tmp_path):
    """At run time: after `import gbe_warp`, the viewer's import and an export add no warp or
    kernel module — but the kernels' two plain-data modules, which import nothing (the plan a
    result records, the trajectory status codes)."""
    code = (
        "import sys, gbe_warp\n"
        "before = set(sys.modules)\n"
        "import gbe_warp.viewer as v\n"
        f"v.export_html({str(point_mass_result)!r}, {str(tmp_path / 'x.html')!r})\n"
        "data = {'gbe_warp.kernels', 'gbe_warp.kernels.plan', 'gbe_warp.kernels.status'}\n"
        "new = sorted(m for m in set(sys.modules) - before - data if m.split('.')[0] == 'warp'"
        " or m.startswith(('gbe_warp.kernels', 'gbe_warp.solver', 'gbe_warp.rollout')))\n"
        "print('NEW', new, 'warp' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "NEW [] False" in done.stdout, done.stdout


def test_dubins_export_holds_scene_trajectories_and_slices(dubins_result, tmp_path):
    page_path = export_html(dubins_result, tmp_path / "dubins.html")
    page = page_path.read_text()
    assert "<script" in page and "MeshCat.Viewer" in page and "http://" not in page.split("MeshCat.Viewer")[1]
    commands = html_commands(page)
    found = objects(commands)
    # Circles of a Dubins scene are discs in the plane; the target square a translucent box.
    assert len(under(found, "/meshcat/obstacles/", "CylinderGeometry")) == 3
    assert under(found, "/meshcat/target/", "BoxGeometry") == ["/meshcat/target/box_0"]
    target = next(c for c in commands if c["type"] == "set_object" and c["path"] == "/meshcat/target/box_0")
    assert target["object"]["materials"][0]["transparent"] is True
    assert found["/meshcat/bounds"][0] == "LineSegments"
    paths = [p for p, (obj, _) in found.items() if obj == "Line" and p.startswith("/meshcat/trajectories/")]
    assert sorted(paths) == [f"/meshcat/trajectories/rollout_{i}/path" for i in range(3)]
    assert len(under(found, "/meshcat/trajectories/", "SphereGeometry")) == 3  # start markers
    cars = [p for p in found if p.endswith("/agent")]
    assert len(cars) == 3 and all(found[p][1] == "BufferGeometry" for p in cars)
    # One animation, agents and the moving obstacle on the same clock (same clip length).
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    assert {f"/meshcat/trajectories/rollout_{i}/agent" for i in range(3)} | {"/meshcat/obstacles/sphere_2"} == set(clips)
    ends = {max(k["time"] for k in clip["tracks"][0]["keys"]) for clip in clips.values()}
    assert len(ends) == 1
    # A car turns with its heading: its quaternion track is not constant.
    car = clips["/meshcat/trajectories/rollout_1/agent"]
    quats = next(t for t in car["tracks"] if t["name"] == ".quaternion")["keys"]
    assert len({tuple(np.round(k["value"], 6)) for k in quats}) > 1
    # Level sets {V <= k} on 8 heading slices, all but the first hidden; a slider to pick one.
    slices = sorted({p.split("/")[3] for p in found if p.startswith("/meshcat/value/")})
    assert len(slices) == 8 and all(s.startswith("heading=") for s in slices)
    hidden = {c["path"] for c in commands if c["type"] == "set_property" and c["property"] == "visible"
              and c["value"] is False}
    assert sum(p.startswith("/meshcat/value/heading=") for p in hidden) == 7
    assert 'id="gbe-slice"' in page


def test_point_mass_export_draws_spheres_and_closed_level_surfaces(point_mass_result):
    data = _data.load(point_mass_result)
    assert data.mode == "space"
    page, summary = render_html(data)
    found = objects(html_commands(page))
    assert len(under(found, "/meshcat/obstacles/", "SphereGeometry")) == 2
    assert under(found, "/meshcat/target/", "BoxGeometry") == ["/meshcat/target/box_0"]
    assert summary.counts == {"obstacles": 2, "target": 1, "keep_in": 0, "rollouts": 2}
    agents = [p for p in found if p.endswith("/agent")]
    assert len(agents) == 2 and all(found[p][1] == "SphereGeometry" for p in agents)
    surfaces = [p for p in under(found, "/meshcat/value/", "BufferGeometry") if found[p][0] == "Mesh"]
    assert surfaces and all("V<=" in p for p in surfaces)


def test_invariant_export_draws_keep_in_and_the_set_below_zero(invariant_result):
    data = _data.load(invariant_result)
    page, _ = render_html(data)
    commands = html_commands(page)
    found = objects(commands)
    assert found["/meshcat/keep_in/sphere_0"][0] == "LineLoop"
    (region,) = [p for p in under(found, "/meshcat/value/", "BufferGeometry") if found[p][0] == "Mesh"]
    assert region.endswith("/V<0")
    cmd = next(c for c in commands if c["type"] == "set_object" and c["path"] == region)
    packed = cmd["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    vertices = np.frombuffer(getattr(packed, "data", packed), np.float32)
    assert np.all(np.isfinite(vertices))
    radius = np.hypot(vertices[0::3], vertices[1::3])
    assert radius.max() == pytest.approx(0.6, abs=0.01)  # the disc V < 0, not the +inf ring beyond 0.8


def test_marching_tetrahedra_sphere_is_closed_with_the_right_volume():
    import trimesh

    x = np.linspace(-1, 1, 31)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    vertices, faces = level_sets.surface(X**2 + Y**2 + Z**2 - 0.5**2, [x, x, x])
    mesh = trimesh.Trimesh(vertices, faces)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * 0.5**3, rel=0.03)  # positive: faces point out


def test_sets_that_meet_the_bounds_are_capped_there():
    import trimesh

    x = np.linspace(-1, 1, 21)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    vertices, faces = level_sets.surface(np.abs(Y) - 0.5, [x, x, x])  # a slab through the whole box
    mesh = trimesh.Trimesh(vertices, faces)
    assert mesh.volume == pytest.approx(2 * 1 * 2, rel=1e-6)
    assert np.allclose(mesh.bounds, [[-1, -0.5, -1], [1, 0.5, 1]])


def test_filled_region_of_a_disc():
    x = np.linspace(-1, 1, 81)
    X, Y = np.meshgrid(x, x, indexing="ij")
    vertices, faces, segments = level_sets.filled(X**2 + Y**2 - 0.25, [x, x])
    tri = vertices[faces]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    assert area == pytest.approx(np.pi * 0.25, rel=0.005)
    assert np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1).sum() == pytest.approx(np.pi, rel=0.005)


def test_min_time_levels_and_heading_slices(dubins_result):
    data = _data.load(dubins_result)
    assert (data.mode, data.display_axes, data.slice_axes, data.heading_axis) == ("plane", (0, 1), (2,), 2)
    sets = level_sets.default_levels(data)
    assert sets and all(not s.strict and 1 <= s.level < data.horizon for s in sets)
    assert [s.label for s in level_sets.default_levels(data, [3, 7])] == ["V<=3", "V<=7"]
    # Requested headings snap to the nearest node, wrapping round 2π.
    h = 2 * np.pi / 12
    (cut,) = level_sets.slices(data, [(2 * np.pi - 0.1 * h,)])
    assert cut.indices == (0,) and cut.label == "heading=0.00"
    (cut,) = level_sets.slices(data, [(3.05 * h,)])
    assert cut.indices == (3,)
    with pytest.raises(GbeError, match="--slice needs 1"):
        level_sets.slices(data, [(1.0, 2.0)])


def test_cli_view_html_and_bad_input(dubins_result, tmp_path):
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    out = tmp_path / "one-slice.html"
    args = parser.parse_args([str(dubins_result), "--html", str(out), "--slice", "1.57", "--levels", "5,10"])
    assert run(args) == 0
    found = objects(html_commands(out.read_text()))
    assert {p.split("/")[3] for p in found if p.startswith("/meshcat/value/")} == {"heading=1.57"}
    assert {p.split("/")[4] for p in found if p.startswith("/meshcat/value/")} <= {"V<=5", "V<=10"}
    with pytest.raises(ResultError, match="no such result file"):
        export_html(tmp_path / "missing.npz", tmp_path / "x.html")
    with pytest.raises(ResultError, match="is not a file"):
        export_html(tmp_path, tmp_path / "x.html")
    bad = tmp_path / "bad.npz"
    np.savez(bad, value=np.zeros(3))
    with pytest.raises(ResultError, match="missing key"):
        export_html(bad, tmp_path / "x.html")
    with pytest.raises(SystemExit):
        parser.parse_args([str(dubins_result), "--slice", "north"])


def _listening(pid: int) -> list[str]:
    """Local addresses (hex, /proc/net/tcp*) of the TCP sockets that process `pid` listens on."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] in inodes and fields[3] == "0A":
                found.append(fields[1])
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc to inspect sockets")
def test_live_viewer_listens_on_loopback_only(point_mass_result):
    from gbe_warp.viewer import server

    lines = []
    viewer, summary = server.serve(_data.load(point_mass_result), announce=lines.append)
    try:
        assert viewer.url.startswith("http://127.0.0.1:") and lines == [f"meshcat viewer: {viewer.url}"]
        addresses = _listening(viewer.process.pid)
        assert len(addresses) == 2  # the web page/websocket and the ZMQ socket
        assert all(a.split(":")[0] == "0100007F" for a in addresses), addresses  # 127.0.0.1, nothing else
        with urllib.request.urlopen(viewer.url, timeout=10) as page:
            assert page.status == 200 and b"MeshCat" in page.read()
        found = objects(html_commands(viewer.static_html()))
        assert len(under(found, "/meshcat/obstacles/", "SphereGeometry")) == 2
        assert summary.counts["rollouts"] == 2
    finally:
        viewer.stop()
    assert viewer.process.poll() is not None


def test_exported_page_renders_in_headless_chromium(dubins_result, tmp_path):
    """The WebGL canvas drew the scene: red obstacle discs and many colours, not a blank page."""
    if find_browser() is None:
        pytest.skip("no Chromium on PATH (Debian: apt-get install -y chromium); CI installs it")
    from PIL import Image

    page = export_html(dubins_result, tmp_path / "dubins.html")
    png = screenshot(page, tmp_path / "dubins.png", size=(800, 600))
    image = np.asarray(Image.open(png).convert("RGB")).astype(int)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    red = (r > 150) & (g < 90) & (b < 90)
    assert red.sum() > 500, f"only {red.sum()} obstacle-red pixels: the scene was not drawn"
    colours = Counter(map(tuple, image.reshape(-1, 3)))
    assert len(colours) > 200
    assert colours.most_common(1)[0][1] < 0.6 * r.size  # not one flat colour


def test_the_page_has_a_legend_for_every_colour(dubins_result, tmp_path):
    """Level sets (value → colour), each rollout (its own colour and how it ended), the regions."""
    from gbe_warp.viewer import draw as drawing
    from gbe_warp.viewer.scene_objects import TRAJECTORY_COLORS

    from gbe_warp.viewer import ViewOptions
    from gbe_warp.viewer._data import load
    from gbe_warp.viewer.level_sets import default_levels

    page = export_html(dubins_result, tmp_path / "legend.html").read_text()
    panel = page.split('<div id="gbe-panel">')[1].split("</div>")[0]
    data = load(dubins_result)
    sets = len(default_levels(data))
    assert sets >= 2 and panel.count("gbe-swatch") == sets + 3 + 2  # the level sets, 3 rollouts, 2 regions
    assert len(drawing.legend(data, ViewOptions())) == sets + 3 + 2
    assert "V ≤" in panel and "reached within" in panel and "rollout 2:" in panel and "obstacles" in panel
    colors = [f"#{c:06x}" for c in TRAJECTORY_COLORS[:3]]
    assert all(c in panel for c in colors) and len(set(colors)) == 3  # a distinct colour per rollout


@pytest.mark.parametrize("argv, words", [
    (["--levels", ",".join(str(k) for k in range(1, 5000))], "--levels: at most 32 levels, got 4999"),
    (["--levels", "1,nan"], "--levels: must be finite numbers"),
    (["--slice", "inf"], "--slice: must be finite numbers"),
    (["--slice", "1"] * 33, "--slice: at most 32 slices, got 33"),
    (["--levels", ",".join(str(k) for k in range(1, 33))] + ["--slice", "1"] * 9, "288 level sets; at most 256"),
    (["--step-seconds", "inf"], "--step-seconds: must be a positive number of seconds"),
    (["--step-seconds", "0"], "--step-seconds: must be a positive number of seconds"),
])
def test_view_options_that_would_exhaust_memory_or_mean_nothing_are_one_line(dubins_result, tmp_path, argv, words):
    """5,000 levels took 24 GB and the kernel's OOM killer before these checks."""
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    out = tmp_path / "x.html"
    with pytest.raises(GbeError, match=re.escape(words)):
        run(parser.parse_args([str(dubins_result), "--html", str(out), *argv]))
    assert not out.exists()
    with pytest.raises(gbe.ProblemError):  # the API's options are the same checks
        export_html(dubins_result, out, levels=tuple(range(1, 40)))


def test_an_html_page_that_cannot_be_written_is_one_line(dubins_result, tmp_path):
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    with pytest.raises(GbeError, match="is a folder; expected a file name such as view.html"):
        run(parser.parse_args([str(dubins_result), "--html", str(tmp_path)]))
    blocker = tmp_path / "file"
    blocker.write_text("x")  # a file where the page's folder would go
    with pytest.raises(GbeError, match="cannot be written"):
        run(parser.parse_args([str(dubins_result), "--html", str(blocker / "view.html")]))
    assert blocker.read_text() == "x"
