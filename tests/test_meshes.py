"""Triangle meshes (gbe_warp/shapes/mesh.py, gbe_warp/mesh_files.py), tested like spheres and
boxes: an icosphere against the analytic sphere, a box mesh against the analytic box (V
identical), rotated, scaled and moved meshes against the transformed box, moving meshes, open and
inside-out meshes, the kernels against the NumPy winding number, loading errors, result files
and the viewer."""

import _shape_kernels as sk
import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj
from gbe_warp.args import region_args
from gbe_warp.errors import ProblemError

trimesh = pytest.importorskip("trimesh")

GRID = gbe.Grid([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [17, 17, 17])  # nodes every 0.125


def _point_mass(obstacles, horizon=5, grid=GRID):
    """x' = x + u with u on the grid's spacing: every next state is a node (exact interpolation)."""
    h = 0.125
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-h] * 3, [h] * 3, [3, 3, 3]), dynamics=dyn.integrator(3),
                       objective=obj.min_time(), horizon=horizon,
                       target=gbe.Region(boxes=(gbe.Box([0.7, 0.7, -1.1], [1.1, 1.1, 1.1]),)), obstacles=obstacles)


def _box_mesh(lower, upper):
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    box = trimesh.creation.box(extents=upper - lower)
    return gbe.Mesh(box.vertices + (lower + upper) / 2, box.faces)


def _values(problem, device):
    solution = gbe.solve(problem, device=device, keep="values")
    return [solution.value(t) for t in range(problem.horizon + 1)]


def test_an_icosphere_is_the_sphere_away_from_its_facets(device):
    """Radius 0.55 (no node within the facets' gap to the sphere: the test checks): the same
    nodes blocked, the same V at every node and t."""
    ico = trimesh.creation.icosphere(subdivisions=3, radius=0.55)
    inner = np.min(np.linalg.norm(ico.triangles_center, axis=1))  # the facets' closest approach (< 0.55)
    r = np.linalg.norm(GRID.nodes(), axis=1)
    assert not np.any((r >= inner - 1e-6) & (r <= 0.55 + 1e-6))
    mesh_problem = _point_mass(gbe.Region(meshes=(gbe.Mesh(ico.vertices, ico.faces),)))
    sphere_problem = _point_mass(gbe.Region(spheres=(gbe.Sphere([0, 0, 0], 0.55),)))
    assert mesh_problem.has_meshes and gbe.plan_step(mesh_problem, "cpu").meshes
    np.testing.assert_array_equal(gbe.region_mask(mesh_problem, device=device),
                                  gbe.region_mask(sphere_problem, device=device))
    with_mesh, with_sphere = _values(mesh_problem, device), _values(sphere_problem, device)
    for a, b in zip(with_mesh, with_sphere):
        assert np.array_equal(a, b)
    assert (with_mesh[0] < mesh_problem.horizon).sum() > 100


@pytest.mark.parametrize("velocity", [None, [0.125, 0.0, -0.125]])
def test_a_box_mesh_is_the_box(device, velocity):
    """Faces on nodes (strictly inside is off the surface, for both), static and moving: V
    identical everywhere, with the engine's plan (the mask, static; the cull, moving) and with the
    per-node cull of the mesh's bounding box (which must change no result)."""
    lower, upper = [-0.5, -0.25, -0.75], [0.25, 0.5, 0.5]
    mesh = _box_mesh(lower, upper)
    mesh = gbe.Mesh(mesh.vertices, mesh.faces, velocity=velocity)
    box_values = _values(_point_mass(gbe.Region(boxes=(gbe.Box(lower, upper, velocity=velocity),))), device)
    problem = _point_mass(gbe.Region(meshes=(mesh,)))
    for plan in {gbe.plan_step(problem, device), gbe.plan_step(problem, device, obstacles="cull")}:
        solution = gbe.solve(problem, device=device, keep="values", plan=plan)
        for t, expected in enumerate(box_values):
            assert np.array_equal(solution.value(t), expected), (plan.describe(), t)


def test_transformed_meshes_are_the_transformed_box(tmp_path, device):
    """A unit cube file, scaled by 0.5, turned 90° about z and moved: the box it becomes; and the
    same file over the state axes (2, 0, 1) is that box with its axes permuted."""
    path = tmp_path / "cube.stl"
    trimesh.creation.box(extents=[1.0, 0.5, 1.5]).export(path)
    placed = gbe.regions.mesh(path, scale=0.5, rotate=[0, 0, 90], translate=[0.25, -0.125, 0.0])
    # extents (0.5, 0.25, 0.75) turned about z: (0.25, 0.5, 0.75), centred at (0.25, -0.125, 0)
    lower, upper = np.array([0.125, -0.375, -0.375]), np.array([0.375, 0.125, 0.375])
    np.testing.assert_allclose(placed.vertices.min(axis=0), lower, atol=1e-12)
    np.testing.assert_allclose(placed.vertices.max(axis=0), upper, atol=1e-12)
    assert np.array_equal(_values(_point_mass(gbe.Region(meshes=(placed,))), device)[0],
                          _values(_point_mass(gbe.Region(boxes=(gbe.Box(lower, upper),))), device)[0])
    swapped = gbe.regions.mesh(path, scale=0.5, rotate=[0, 0, 90], translate=[0.25, -0.125, 0.0], axes=(2, 0, 1))
    y = np.random.default_rng(0).uniform(-1, 1, (3000, 3))
    np.testing.assert_array_equal(swapped.contains(y), placed.contains(y[:, [2, 0, 1]]))


def test_kernels_match_the_numpy_winding_number_and_distance(device):
    torus = trimesh.creation.torus(0.6, 0.25, major_sections=24, minor_sections=12)
    mesh = gbe.Mesh(torus.vertices, torus.faces, velocity=[0.1, 0, 0])
    y = np.random.default_rng(1).uniform(-1, 1, (1500, 3)).astype(np.float32).astype(np.float64)
    for t in (0.0, 2.0):
        got = sk.evaluate(region_args(gbe.Region(meshes=(mesh,)), 3, device), 3, y, t, device=device)
        winding, distance = mesh.winding_number(y, t), mesh.distance(y, t)
        inside = (winding >= 0.5) & (distance > mesh.surface)
        far = distance > 1e-4
        assert 0.05 < inside.mean() < 0.5 and np.all((winding < 0.02) | (winding > 0.98))  # closed: 0 or 1
        np.testing.assert_array_equal(got["contains"][far], inside[far].astype(np.int32))
        np.testing.assert_allclose(got["distance"], np.where(inside, -distance, distance), atol=2e-5)
        np.testing.assert_array_equal(got["culled"], got["contains"])


def test_open_and_inside_out_meshes_give_the_documented_inside(tmp_path):
    """A box without its top: the winding number is 5/6 at its centre (inside) and below 1/2 just
    above the opening (outside). Faces given inside out to gbe.Mesh contain nothing (winding −1);
    the loader orients a closed mesh, so the same faces from a file contain the box again."""
    box = trimesh.creation.box(extents=[1, 1, 1])
    top = box.triangles_center[:, 2] > 0.49
    open_box = gbe.Mesh(box.vertices, box.faces[~top])
    assert open_box.winding_number(np.zeros((1, 3)))[0] == pytest.approx(5 / 6)
    assert open_box.contains(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.45]])).tolist() == [True, True]
    assert not open_box.contains(np.array([[0.0, 0.0, 0.6]]))[0]
    inverted = gbe.Mesh(box.vertices, box.faces[:, ::-1])
    y = np.random.default_rng(2).uniform(-0.45, 0.45, (200, 3))
    assert not inverted.contains(y).any()
    path = tmp_path / "inverted.obj"
    trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False).export(path)
    assert gbe.regions.mesh(path).contains(y).all()


def test_bad_mesh_files_are_one_line_errors(tmp_path, capfd):
    from gbe_warp import cli

    (tmp_path / "garbage.stl").write_text("not a mesh")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    trimesh.creation.icosphere(subdivisions=2).export(tmp_path / "big.stl")
    for name, words in (("garbage.stl", "no triangles"), ("missing.stl", "no such file"), ("nan.obj", "not finite"),
                        ("flat.obj", "degenerate")):
        with pytest.raises(ProblemError) as err:
            gbe.regions.mesh(tmp_path / name)
        assert err.value.key == "path" and words in err.value.reason, str(err.value)
    from gbe_warp.mesh_files import load_mesh

    with pytest.raises(ProblemError, match="320 faces; at most 100"):
        load_mesh(tmp_path / "big.stl", max_faces=100)
    huge = tmp_path / "huge.stl"
    with open(huge, "wb") as f:  # sparse: 3 GiB that are never read
        f.truncate(3 << 30)
    with pytest.raises(ProblemError, match="3,072 MiB; a mesh of at most 200,000 faces takes at most 99 MiB"):
        load_mesh(huge)
    scene = tmp_path / "room.toml"
    scene.write_text("""
horizon = 2
[dynamics]
model = "integrator"
[states]
lower = [-1.0, -1.0, -1.0]
upper = [1.0, 1.0, 1.0]
points = 5
[inputs]
lower = [-0.5, -0.5, -0.5]
upper = [0.5, 0.5, 0.5]
points = 3
[objective]
kind = "min_time"
[[target.boxes]]
lower = [0.5, 0.5, 0.5]
upper = [1.0, 1.0, 1.0]
[[obstacles.meshes]]
path = "nan.obj"
""")
    code = cli.main(["solve", str(scene), "--device", "cpu", "-o", str(tmp_path / "out.npz")])
    err = capfd.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "obstacles.meshes[0].path" in err and "room.toml" in err


def test_meshes_in_result_files_and_the_viewer(tmp_path):
    pytest.importorskip("meshcat")
    from test_viewer import html_commands, objects

    from gbe_warp.viewer import _data, export_html

    mesh = gbe.Mesh(*(lambda m: (m.vertices, m.faces))(trimesh.creation.icosphere(subdivisions=1, radius=0.4)))
    problem = _point_mass(gbe.Region(meshes=(mesh,)), horizon=2)
    out = tmp_path / "m.npz"
    gbe.solve(problem, device="cpu").save(out)
    result = gbe.read_result(out)
    assert result["obstacle_meshes"].shape == (1, 15) and result["obstacle_meshes_0_faces"].shape == (80, 3)
    view = _data.load(out)
    assert view.obstacles == (mesh,)
    commands = html_commands(export_html(out, tmp_path / "m.html").read_text())
    assert objects(commands)["/meshcat/obstacles/mesh_0"][1] == "BufferGeometry"


def test_the_warehouse_scene_flies_through_its_doorway():
    """scenes/warehouse.toml (horizon cut to 40; the starts need 27–35 steps): every start reaches
    the bay, no step's state is inside the mesh, and each path's states within the wall's slab
    are in its doorway (on its frame at most: only the steps' states are tested)."""
    problem = gbe.load_scene(gbe.__path__[0] + "/../scenes/warehouse.toml", horizon=40)
    mesh = problem.obstacles.meshes[0]
    assert mesh.source == "warehouse.stl" and len(mesh.faces) == 360
    paths = gbe.solve(problem, device="cpu", keep="values").rollout()
    assert len(paths) == 3 and all(p.reached_target for p in paths), [p.status_text for p in paths]
    for p in paths:
        assert not mesh.contains(p.states).any()
        slab = p.states[(p.states[:, 0] > 4.8) & (p.states[:, 0] < 5.2)]
        assert len(slab) and np.all((slab[:, 1] >= 3.5) & (slab[:, 1] <= 4.5) & (slab[:, 2] <= 2.2)), slab


def test_a_moving_icosphere_is_the_moving_sphere(device):
    """Both moving two cells a step along y, into the target: no node is ever within the facets'
    gap (the centre stays on nodes), so V is identical at every node and t."""
    ico = trimesh.creation.icosphere(subdivisions=3, radius=0.55)
    velocity = [0.0, 0.25, 0.0]
    mesh = gbe.Mesh(ico.vertices + [0.875, -0.75, 0], ico.faces, velocity=velocity)
    sphere = gbe.Sphere([0.875, -0.75, 0.0], 0.55, velocity=velocity)
    moving_mesh = _values(_point_mass(gbe.Region(meshes=(mesh,))), device)
    moving_sphere = _values(_point_mass(gbe.Region(spheres=(sphere,))), device)
    for a, b in zip(moving_mesh, moving_sphere):
        assert np.array_equal(a, b)
    static = _values(_point_mass(gbe.Region(spheres=(gbe.Sphere([0.875, -0.75, 0.0], 0.55),))), device)
    assert any(not np.array_equal(a, b) for a, b in zip(static, moving_sphere))  # the motion matters


def test_a_mesh_section_is_a_2d_world(tmp_path, device):
    """[[obstacles.polygons]] with `mesh` and `height`: the warehouse cut at z = 1 (an outer ring
    and seven part outlines, even-odd) tests like the 3-D mesh at z = 1, and solves from a scene."""
    from gbe_warp.mesh_files import mesh_section

    warehouse = gbe.__path__[0] + "/../scenes/warehouse.stl"
    cut = mesh_section(warehouse, height=1.0)
    assert len(cut.holes) == 7
    xy = np.random.default_rng(3).uniform([0, 0], [10, 8], (5000, 2))
    solid = gbe.regions.mesh(warehouse)
    np.testing.assert_array_equal(cut.contains(xy), solid.contains(np.column_stack([xy, np.ones(len(xy))])))
    with pytest.raises(ProblemError, match="does not cut"):
        mesh_section(warehouse, height=9.0)
    scene = tmp_path / "plan.toml"
    (tmp_path / "w.stl").write_bytes(open(warehouse, "rb").read())
    scene.write_text("""
horizon = 40
[dynamics]
model = "integrator"
[states]
lower = [0.0, 0.0]
upper = [10.0, 8.0]
points = [41, 33]
[inputs]
lower = [-0.25, -0.25]
upper = [0.25, 0.25]
points = [3, 3]
[objective]
kind = "min_time"
[[target.boxes]]
lower = [9.0, 3.0]
upper = [10.0, 5.0]
[[obstacles.polygons]]
mesh = "w.stl"
height = 1.0
[[rollouts]]
start = [0.5, 0.5]
""")
    problem = gbe.load_scene(scene)
    assert problem.obstacles.polygons[0] == cut
    path = gbe.solve(problem, device=device, keep="values").rollout()[0]
    assert path.reached_target and not cut.contains(path.states).any()
    scene.write_text(scene.read_text().replace('mesh = "w.stl"', 'mesh = "nowhere.stl"'))
    with pytest.raises(gbe.SceneError) as err:
        gbe.load_scene(scene)
    assert err.value.key == "obstacles.polygons[0].mesh" and "no such file" in err.value.reason
