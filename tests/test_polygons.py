"""Polygons (gbe_warp/shapes/polygon.py), tested like spheres and boxes: the kernels against an
independent brute force (the winding number by summed angles, not the even-odd crossings the
shape uses), holes, strict insideness on edges, the exact signed distance, the cull, rows and
result files, and solves: a rectangle polygon gives V identical to the same box, static and
moving, and a polygon in other state axes tests those axes."""

import _shape_kernels as sk
import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj
from gbe_warp.args import region_args
from gbe_warp.errors import ProblemError

#: An L-shaped floor with a square hole and a triangular one (non-convex, holes, diagonal edges).
OUTER = [[-1.5, -1.5], [1.5, -1.5], [1.5, 0.25], [0.0, 0.25], [0.0, 1.5], [-1.5, 1.5]]
HOLES = ([[-1.0, -1.0], [-0.25, -1.0], [-0.25, -0.25], [-1.0, -0.25]], [[0.5, -1.0], [1.2, -0.9], [0.8, -0.2]])


def winding_inside(rings, p):
    """Inside the polygon by winding numbers (outer ring counter-clockwise or not): the sum over
    rings of |winding| is odd — an independent test from the even-odd crossing count."""
    total = np.zeros(len(p), dtype=int)
    for ring in rings:
        ring = np.asarray(ring, dtype=np.float64)
        a = ring[None, :, :] - p[:, None, :]
        b = np.roll(ring, -1, axis=0)[None, :, :] - p[:, None, :]
        angle = np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], (a * b).sum(-1)).sum(-1)
        total += np.abs(np.rint(angle / (2 * np.pi))).astype(int)
    return total % 2 == 1


def segment_distance(rings, p):
    best = np.full(len(p), np.inf)
    for ring in rings:
        ring = np.asarray(ring, dtype=np.float64)
        for a, b in zip(ring, np.roll(ring, -1, axis=0)):
            e = b - a
            s = np.clip(((p - a) @ e) / (e @ e), 0, 1)
            best = np.minimum(best, np.linalg.norm(p - a - s[:, None] * e, axis=1))
    return best


def _points(count, n=2, seed=0):
    return np.random.default_rng(seed).uniform(-2.0, 2.0, (count, n)).astype(np.float32).astype(np.float64)


@pytest.mark.parametrize("n", [2, 3])
def test_kernel_and_numpy_match_the_winding_number(device, n):
    polygon = gbe.Polygon(OUTER, HOLES)
    y = _points(4000, n)
    got = sk.evaluate(region_args(gbe.Region(polygons=(polygon,)), n, device), n, y, 0.0, device=device)
    rings = (OUTER, *HOLES)
    inside = winding_inside(rings, y[:, :2])
    dist = segment_distance(rings, y[:, :2])
    far = dist > 1e-4
    assert far.mean() > 0.99 and 0.2 < inside.mean() < 0.8
    np.testing.assert_array_equal(polygon.contains(y)[far], inside[far])
    np.testing.assert_array_equal(got["contains"][far], inside[far].astype(np.int32))
    np.testing.assert_allclose(polygon.signed_distance(y), np.where(inside, -dist, dist), atol=1e-12)
    np.testing.assert_allclose(got["distance"], np.where(inside, -dist, dist), atol=2e-6)
    np.testing.assert_allclose(got["keep_in"], got["distance"])


def test_edges_and_vertices_are_outside(device):
    """Strictly inside: points on an edge or a vertex (float32-exact here) are outside, in both."""
    polygon = gbe.Polygon([[0, 0], [2, 0], [2, 1], [0, 1]])
    on = np.array([[1.0, 0.0], [2.0, 0.5], [0.0, 0.0], [0.5, 1.0], [0.0, 0.75]])
    assert not polygon.contains(on).any()
    got = sk.evaluate(region_args(gbe.Region(polygons=(polygon,)), 2, device), 2, on, 0.0, device=device)
    np.testing.assert_array_equal(got["contains"], 0)
    np.testing.assert_array_equal(got["distance"], 0.0)
    inward = on + 1e-3 * np.sign([1.0, 0.5] - on)
    np.testing.assert_array_equal(polygon.contains(inward), True)


def test_moving_polygons_and_other_axes():
    """A moving polygon at t is the static one translated by t · velocity; axes (2, 0) test the
    third coordinate as x and the first as y."""
    moving = gbe.Polygon(OUTER, HOLES, velocity=[0.25, -0.5])
    y = _points(2000)
    for t in (0.0, 1.0, 2.5):
        np.testing.assert_array_equal(moving.contains(y, t), gbe.Polygon(OUTER, HOLES).contains(y - t * np.array(
            [0.25, -0.5])))
    swapped = gbe.Polygon(OUTER, HOLES, axes=(2, 0))
    y3 = _points(2000, 3, seed=1)
    np.testing.assert_array_equal(swapped.contains(y3), gbe.Polygon(OUTER, HOLES).contains(y3[:, [2, 0]]))
    assert swapped.ndim == 3 and swapped.tested_axes == {0, 2}


def test_cull_answers_as_contains(device):
    """Boxes near and away from the polygon: the cull's answer is the full test's."""
    shapes = (gbe.Polygon(OUTER, HOLES), gbe.Polygon([[1.6, 1.6], [1.9, 1.6], [1.75, 1.9]], velocity=[-0.1, 0.0]))
    rng = np.random.default_rng(5)
    centre = rng.uniform(-2, 2, (200, 2))
    half = rng.uniform(0.0, 0.6, (200, 2))
    lo, hi = (centre - half).astype(np.float32), (centre + half).astype(np.float32)
    y = rng.uniform(lo, hi).astype(np.float32)
    t = rng.choice([0.0, 1.5], 200)
    got = sk.evaluate(region_args(gbe.Region(polygons=shapes), 2, device), 2, y, t, lo, hi, device=device)
    np.testing.assert_array_equal(got["culled"], got["contains"])
    assert got["contains"].any() and (got["candidates"][:, 1] == 0).any()


def test_rows_round_trip_and_tampered_rows_are_refused():
    polygon = gbe.Polygon(OUTER, HOLES, axes=(1, 2), velocity=[0.5, 0.0])
    row = polygon.pack(3)
    back = gbe.Polygon.from_row(row, 3)
    assert back.axes == (1, 2) and back.velocity == (0.5, 0.0) and len(back.holes) == 2
    np.testing.assert_array_equal(back.pack(3), row)
    padded = np.pad(row, (0, 7))
    np.testing.assert_array_equal(gbe.Polygon.from_row(padded, 3).pack(3), row)
    for change in (lambda r: r.__setitem__(8, 999.0), lambda r: r.__setitem__(-1, 0.123),
                   lambda r: r.__setitem__(0, 0.5), lambda r: r.__setitem__(slice(9, 11), np.nan)):
        bad = padded.copy()
        change(bad)
        with pytest.raises(ProblemError):
            gbe.Polygon.from_row(bad, 3)
    with pytest.raises(ProblemError):
        polygon.pack(2)  # names axis 2 of a 2-D state


@pytest.mark.parametrize("kwargs, key", [
    (dict(points=[[0, 0], [1, 0]]), "points"),
    (dict(points=[[0, 0], [1, 1], [2, 2]]), "points"),
    (dict(points=[[0, 0], [1, 0], [np.nan, 1]]), "points"),
    (dict(points=[[0, 0], [1, 0], [0, 1]], holes=[[[0.1, 0.1], [0.2, 0.1]]]), "holes[0]"),
    (dict(points=[[0, 0], [1, 0], [0, 1]], axes=(0, 0)), "axes"),
    (dict(points=[[0, 0], [1, 0], [0, 1]], velocity=[1.0]), "velocity"),
    (dict(points=np.zeros((5000, 2)) + np.arange(5000)[:, None] * [1, 0] + [[0, 0]]), "points"),
])
def test_invalid_polygons_name_the_key(kwargs, key):
    with pytest.raises(ProblemError) as err:
        gbe.Polygon(**kwargs)
    assert err.value.key == key


def _maze(obstacles, horizon=6):
    grid = gbe.Grid([-2, -2], [2, 2], [17, 17])
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.25, -0.25], [0.25, 0.25], [3, 3]),
                       dynamics=dyn.integrator(2), objective=obj.min_time(), horizon=horizon,
                       target=gbe.Region(boxes=(gbe.Box([1.2, 1.2], [2.1, 2.1]),)), obstacles=obstacles)


@pytest.mark.parametrize("velocity", [None, [0.05, -0.1]])
def test_a_rectangle_polygon_solves_exactly_as_the_box(device, velocity):
    """V for every t identical (bit for bit) with a rectangle as a polygon and as a box, static
    (the mask) and moving (the cull), with the engine's plan and with the per-node cull of the
    polygon's bounding box and the test at every input (which must change no result)."""
    box = gbe.Box([-0.6, -1.1], [0.4, 0.9], velocity=velocity)
    rect = gbe.Polygon([[-0.6, -1.1], [0.4, -1.1], [0.4, 0.9], [-0.6, 0.9]], velocity=velocity)
    as_box = gbe.solve(_maze(gbe.Region(boxes=(box,))), device=device, keep="values")
    problem = _maze(gbe.Region(polygons=(rect,)))
    for plan in {gbe.plan_step(problem, device, obstacles=test) for test in (None, "cull", "each")}:
        as_polygon = gbe.solve(problem, device=device, keep="values", plan=plan)
        for t in range(problem.horizon + 1):
            assert np.array_equal(as_polygon.value(t), as_box.value(t)), (plan.describe(), t)
    assert (as_box.value(0) < problem.horizon).sum() > 20


def test_polygon_scenes_and_result_files(tmp_path):
    scene = tmp_path / "floor.toml"
    scene.write_text("""
name = "floor"
horizon = 4
[dynamics]
model = "integrator"
[states]
lower = [-2.0, -2.0]
upper = [2.0, 2.0]
points = [9, 9]
[inputs]
lower = [-0.5, -0.5]
upper = [0.5, 0.5]
points = [3, 3]
[objective]
kind = "min_time"
[[target.boxes]]
lower = [1.0, 1.0]
upper = [2.5, 2.5]
[[obstacles.polygons]]
points = [[-1.5, -1.5], [1.5, -1.5], [1.5, 0.25], [0.0, 0.25], [0.0, 1.5], [-1.5, 1.5]]
holes = [[[-1.0, -1.0], [-0.25, -1.0], [-0.25, -0.25], [-1.0, -0.25]]]
velocity = [0.0, 0.1]
[[rollouts]]
start = [-1.9, 1.9]
""")
    problem = gbe.load_scene(scene)
    assert problem.obstacles.polygons == (gbe.Polygon(OUTER, HOLES[:1], velocity=[0.0, 0.1]),)
    solution = gbe.solve(problem, device="cpu", keep="values")
    out = tmp_path / "floor.npz"
    solution.save(out)
    result = gbe.read_result(out)
    assert result["obstacle_polygons"].shape[0] == 1
    from gbe_warp.viewer import _data

    view = _data.load(out)
    assert view.obstacles[0] == gbe.Polygon.from_row(problem.obstacles.polygons[0].pack(2), 2)


@pytest.mark.parametrize("edit, key, words", [
    ("points = [[0.0, 0.0], [1.0, 0.0]]", "obstacles.polygons[0].points", "at least 3"),
    ("points = 3", "obstacles.polygons[0].points", "expected a list"),
    ("points = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]\naxes = [0, 5]", "obstacles.polygons[0].axes", "names axis 5"),
    ("points = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]\nholes = [[[0.1, 0.1]]]", "obstacles.polygons[0].holes[0]",
     "at least 3"),
    ("pionts = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]", "obstacles.polygons[0].pionts", "did you mean 'points'"),
])
def test_bad_polygon_scene_keys(tmp_path, edit, key, words):
    scene = tmp_path / "bad.toml"
    scene.write_text(f"""
horizon = 2
[dynamics]
model = "integrator"
[states]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
points = [5, 5]
[inputs]
lower = [-0.5, -0.5]
upper = [0.5, 0.5]
points = [3, 3]
[objective]
kind = "min_time"
[[target.boxes]]
lower = [0.5, 0.5]
upper = [1.0, 1.0]
[[obstacles.polygons]]
{edit}
""")
    with pytest.raises(gbe.SceneError) as err:
        gbe.load_scene(scene)
    assert err.value.key == key and words in err.value.reason, str(err.value)


def test_the_viewer_draws_polygons_as_walls(tmp_path):
    """The exported page holds one wall mesh per polygon, with two triangles per edge."""
    pytest.importorskip("meshcat")
    from test_viewer import html_commands, objects

    from gbe_warp.viewer import export_html

    problem = _maze(gbe.Region(polygons=(gbe.Polygon(OUTER, HOLES), gbe.Polygon([[1.6, 1.6], [1.9, 1.6], [1.75, 1.9]]))),
                    horizon=2)
    result = tmp_path / "maze.npz"
    gbe.solve(problem, device="cpu").save(result)
    commands = html_commands(export_html(result, tmp_path / "maze.html").read_text())
    walls = {p: o for p, o in objects(commands).items() if "/obstacles/polygon_" in p}
    assert sorted(walls) == ["/meshcat/obstacles/polygon_0", "/meshcat/obstacles/polygon_1"]
    assert all(geometry == "BufferGeometry" for _, geometry in walls.values())
    faces = next(c for c in commands if c["type"] == "set_object" and c["path"] == "/meshcat/obstacles/polygon_0")
    index = faces["object"]["geometries"][0]["data"]["index"]["array"]
    index = np.frombuffer(getattr(index, "data", index), dtype=np.uint32)  # a msgpack typed array
    edges = len(OUTER) + sum(len(h) for h in HOLES)
    assert index.size == 2 * 3 * edges and index.max() == 4 * edges - 1


def test_the_floor_plan_scene_reaches_its_room_from_every_start():
    """scenes/floor_plan.toml (its horizon cut to 60 steps; the starts need 53 and 33): every
    listed start reaches the target, and no step's state is inside a wall or a pillar."""
    problem = gbe.load_scene(gbe.__path__[0] + "/../scenes/floor_plan.toml", horizon=60)
    assert len(problem.obstacles.polygons) == 3 and problem.starts
    paths = gbe.solve(problem, device="cpu", keep="values").rollout()
    assert all(p.reached_target for p in paths), [p.status_text for p in paths]
    for p in paths:
        assert not any(problem.obstacles.contains(p.states[k], k) for k in range(len(p.states)))


def test_a_keep_in_polygon_is_the_keep_in_box(device):
    """The invariant-set objective (max of g_t) with a rectangle polygon as the keep-in set gives V
    identical to the same box (both levels are the exact signed distance)."""
    grid = gbe.Grid([-1, -1], [1, 1], [17, 17])
    base = dict(grid=grid, inputs=gbe.input_grid([-0.125, -0.125], [0.125, 0.125], [3, 3]),
                dynamics=dyn.linear([[1.05, 0.1], [0.0, 1.05]], np.eye(2)), objective=obj.max_invariant(), horizon=5)
    rect = gbe.Polygon([[-0.6, -0.5], [0.7, -0.5], [0.7, 0.55], [-0.6, 0.55]])
    with_polygon = gbe.solve(gbe.Problem(keep_in=gbe.Region(polygons=(rect,)), **base), device=device, keep="values")
    with_box = gbe.solve(gbe.Problem(keep_in=gbe.Region(boxes=(gbe.Box([-0.6, -0.5], [0.7, 0.55]),)), **base),
                         device=device, keep="values")
    for t in range(6):
        np.testing.assert_allclose(with_polygon.value(t), with_box.value(t), atol=1e-6)
    assert 0 < (with_box.value(0) < 0).sum() < grid.size
