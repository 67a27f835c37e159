"""Scene files: loading the bundled scenes, the scene keys, and every validation error."""

import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import SceneError
from gbe_warp._scene_catalog import bundled_scenes, describe_bundled, resolve_scene
from gbe_warp.scene import load_scene, scene_from_dict

sys.path.insert(0, str(Path(__file__).parent / "data"))
from scene_cases import BAD_SCENES, BASE, RANDOM, edit  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
REQUIRED_SCENES = {"dubins", "point_mass", "point_mass_moving", "invariant_set", "invariant_set_fine",
                   "double_integrator", "planar_double_integrator"}


def write(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_base_scene_loads(tmp_path):
    p = load_scene(write(tmp_path, BASE))
    assert p.name == "tiny" and p.description == "a tiny test scene"
    assert p.grid.points == (9, 9) and p.horizon == 5
    assert p.inputs.shape == (9, 2)
    assert p.dynamics.name == "integrator" and p.objective.kind == "min_time"
    assert len(p.obstacles.spheres) == 1 and len(p.target.boxes) == 1
    assert p.starts == ((-0.25, 0.75),)


def test_public_wrapper_and_horizon_override(tmp_path):
    path = write(tmp_path, BASE)
    assert gbe.load_scene(path, horizon=2).horizon == 2
    assert load_scene(path).horizon == 5


def test_name_defaults_to_file_stem(tmp_path):
    p = load_scene(write(tmp_path, BASE.replace('name = "tiny"\n', ""), "my_scene.toml"))
    assert p.name == "my_scene"


@pytest.mark.parametrize("case", BAD_SCENES, ids=[c[0] for c in BAD_SCENES])
def test_bad_scene(tmp_path, case):
    _, text, key, words = case
    path = write(tmp_path, text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    err = info.value
    assert err.path == str(path)
    assert err.key == key, str(err)
    assert words in err.reason, str(err)
    message = str(err)
    assert "\n" not in message and message.startswith(str(path))


_GRID_INPUTS = "[inputs]\nlower = [-0.25, -0.25]\nupper = [0.25, 0.25]\npoints = [3, 3]"
_STATES = "lower = [-1.0, -1.0]\nupper = [1.0, 1.0]\npoints = [9, 9]"
_LINEAR = 'model = "linear"\nA = [[1, 0], [0, 1]]\nB = [[1, 0], [0, 1]]'

# Values the domain (Grid, input_grid, Problem, the models, Objective, the shapes) rejects: the scene
# reader only reads them, and the error still names the file and the full dotted key.
DOMAIN_CHECKED = [
    ("states-lower-inf", edit("lower = [-1.0, -1.0]", "lower = [-inf, -1.0]"), "states.lower[0]", "finite"),
    ("states-upper-nan", edit("upper = [1.0, 1.0]", "upper = [1.0, nan]"), "states.upper[1]", "finite"),
    ("states-points-one-for-all", edit("points = [9, 9]", "points = 1"), "states.points", "at least 2"),
    ("horizon-inf", edit("horizon = 5", "horizon = inf"), "horizon", "whole number"),
    ("horizon-negative", edit("horizon = 5", "horizon = -2"), "horizon", "at least 1"),
    ("inputs-lower-inf", edit("lower = [-0.25, -0.25]", "lower = [-inf, -0.25]"), "inputs.lower[0]", "finite"),
    ("inputs-points-fraction", edit("points = [3, 3]", "points = [3, 2.5]"), "inputs.points[1]", "whole number"),
    ("inputs-points-one-for-all", edit("points = [3, 3]", "points = 0"), "inputs.points", "at least 1"),
    ("inputs-lower-scalar", edit(_GRID_INPUTS, "[inputs]\nlower = -0.25\nupper = 0.25\npoints = 3"),
     "inputs.lower", "takes 2 input axes"),
    ("inputs-values-inf", edit(_GRID_INPUTS, "[inputs]\nvalues = [[0, 0], [inf, 0]]"), "inputs.values[1]", "finite"),
    ("inputs-values-empty", edit(_GRID_INPUTS, "[inputs]\nvalues = []"), "inputs.values", "non-empty"),
    ("inputs-values-wide", edit(_GRID_INPUTS, "[inputs]\nvalues = [[0, 0, 0]]"), "inputs.values[0]",
     "takes 2 input axes"),
    ("radius-inf", edit("radius = 0.3", "radius = inf"), "obstacles.spheres[0].radius", "non-negative number"),
    ("center-nan", edit("center = [0.0, 0.0]", "center = [nan, 0.0]"), "obstacles.spheres[0].center", "finite"),
    ("center-empty", edit("center = [0.0, 0.0]", "center = []"), "obstacles.spheres[0].center", "non-empty"),
    ("box-upper-inf", edit("upper = [1.0, 1.0]\n\n[[obs", "upper = [1.0, inf]\n\n[[obs"), "target.boxes[0].upper",
     "finite"),
    ("box-3d", edit("lower = [0.5, 0.5]\nupper = [1.0, 1.0]", "lower = [0.5, 0.5, 0]\nupper = [1.0, 1.0, 1]"),
     "target.boxes[0].lower", "the state has 2"),
    ("start-inf", edit("start = [-0.25, 0.75]", "start = [-0.25, inf]"), "rollouts[0].start", "finite"),
    ("start-empty", edit("start = [-0.25, 0.75]", "start = []"), "rollouts[0].start", "the state has 2"),
    ("step-cost-inf", edit('kind = "min_time"', 'kind = "additive"\nstep_cost = inf'), "objective.step_cost",
     "finite"),
    ("step-cost-list", edit('kind = "min_time"', 'kind = "additive"\nstep_cost = [1, 2]'), "objective.step_cost",
     "expected a number"),
    ("state-weight-nan", edit('kind = "min_time"', 'kind = "additive"\nstate_weight = [1, nan]'),
     "objective.state_weight", "finite"),
    ("disturbances-empty", edit('kind = "min_time"', 'kind = "expectation"\ndisturbances = []'),
     "objective.disturbances", "non-empty"),
    ("probabilities-nan", edit('kind = "min_time"', 'kind = "expectation"\ndisturbances = [0, 1]\n'
                                                     "probabilities = [nan, 0.5]"),
     "objective.probabilities", "finite"),
    ("stop-nan", edit('kind = "min_time"', 'kind = "stopped_additive"\nstop_elsewhere = nan'),
     "objective.stop_elsewhere", "finite"),
    ("switched-1d", edit('model = "integrator"', 'model = "switched"').replace(
        _STATES, "lower = [-1]\nupper = [1]\npoints = 9"), "states.lower", "2 state axes"),
    ("dubins-speed-inf", edit('model = "integrator"', 'model = "dubins"\nspeed = inf').replace(
        _STATES, "lower = [-1, -1, 0]\nupper = [1, 1, 6]\npoints = 5"), "dynamics.speed", "finite"),
    ("linear-A-inf", edit('model = "integrator"', _LINEAR.replace("[1, 0], [0, 1]]\nB", "[1, inf], [0, 1]]\nB")),
     "dynamics.A[0][1]", "finite"),
    ("linear-A-ragged", edit('model = "integrator"', _LINEAR.replace("[1, 0], [0, 1]]\nB", "[1, 0], [1]]\nB")),
     "dynamics.A[1]", "has 1 entry"),
    ("linear-B-5-columns", edit('model = "integrator"', _LINEAR.replace("B = [[1, 0], [0, 1]]",
                                                                        "B = [[1, 0, 0, 0, 0], [0, 1, 0, 0, 0]]")),
     "dynamics.B", "5 columns"),
    ("random-upper-inf", BASE + RANDOM.replace("upper = [1.0, 1.0]", "upper = [inf, 1.0]"),
     "obstacles.random_spheres[0].upper[0]", "finite"),
    ("random-radius-nan", BASE + RANDOM.replace("radius = [0.1, 0.2]", "radius = [nan, 0.2]"),
     "obstacles.random_spheres[0].radius[0]", "finite"),
]


@pytest.mark.parametrize("case", DOMAIN_CHECKED, ids=[c[0] for c in DOMAIN_CHECKED])
def test_domain_checks_name_the_scene_key(tmp_path, case):
    _, text, key, words = case
    path = write(tmp_path, text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    err = info.value
    assert err.key == key and words in err.reason, str(err)
    assert "\n" not in str(err) and str(err).startswith(str(path))


def test_horizon_override_is_checked_by_the_problem(tmp_path):
    with pytest.raises(SceneError) as info:
        load_scene(write(tmp_path, BASE), horizon=0)
    assert info.value.key == "horizon (override)" and "at least 1" in info.value.reason


def test_model_parameters_and_objective_options_come_from_the_registries(tmp_path):
    for name, model in gbe.dynamics.MODELS.items():
        text = edit('model = "integrator"', f'model = "{name}"\nbogus = 1')
        with pytest.raises(SceneError) as info:
            load_scene(write(tmp_path, text))
        assert info.value.key == "dynamics.bogus"
        assert info.value.reason.endswith(", ".join(("model",) + model.params)), str(info.value)
    for kind, options in gbe.objectives.OPTIONS.items():
        text = edit('kind = "min_time"', f'kind = "{kind}"\nbogus = 1')
        with pytest.raises(SceneError) as info:
            load_scene(write(tmp_path, text))
        assert info.value.key == "objective.bogus"
        assert info.value.reason.endswith(", ".join(("kind",) + options)), str(info.value)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(SceneError, match="no such file"):
        load_scene(tmp_path / "nope.toml")
    with pytest.raises(SceneError, match="is a folder"):
        load_scene(tmp_path)


def test_not_utf8(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b'name = "\xff\xfe"\n')
    with pytest.raises(SceneError):
        load_scene(path)


def test_pi_strings_and_scalars(tmp_path):
    text = BASE.replace("upper = [1.0, 1.0]\npoints = [9, 9]", 'upper = ["pi", "2*pi"]\npoints = 9', 1)
    text = text.replace("start = [-0.25, 0.75]", 'start = ["-0.5pi/2", "pi/4"]')
    p = load_scene(write(tmp_path, text))
    assert p.grid.upper == (math.pi, 2 * math.pi) and p.grid.points == (9, 9)
    assert p.starts[0] == pytest.approx((-0.25 * math.pi, 0.25 * math.pi))
    bad = BASE.replace('upper = [1.0, 1.0]\npoints', 'upper = ["tau", 1.0]\npoints', 1)
    with pytest.raises(SceneError, match=r"states\.upper\[0\]: expected a number, got string 'tau'"):
        load_scene(write(tmp_path, bad))


def test_input_values_list(tmp_path):
    text = BASE.replace("[inputs]\nlower = [-0.25, -0.25]\nupper = [0.25, 0.25]\npoints = [3, 3]\n",
                        "[inputs]\nvalues = [[0, 0], [0.25, 0], [0, 0.25]]\n")
    p = load_scene(write(tmp_path, text))
    np.testing.assert_array_equal(p.inputs, [[0, 0], [0.25, 0], [0, 0.25]])


def test_input_values_flat_for_one_input_axis(tmp_path):
    text = """
horizon = 3
[dynamics]
model = "integrator"
[states]
lower = [-1]
upper = [1]
points = 11
[inputs]
values = [-0.2, 0, 0.2]
[objective]
kind = "min_time"
[[target.spheres]]
center = [0.5]
radius = 0.1
"""
    p = load_scene(write(tmp_path, text))
    assert p.inputs.shape == (3, 1) and p.grid.ndim == 1


def test_random_spheres_are_reproducible(tmp_path):
    text = BASE + RANDOM + "velocity = [-0.1, 0.1]\n"
    a = load_scene(write(tmp_path, text, "a.toml"))
    b = load_scene(write(tmp_path, text, "b.toml"))
    assert a.obstacles == b.obstacles
    spheres = a.obstacles.spheres[1:]
    assert len(spheres) == 3
    rng = np.random.default_rng(1)
    centers = rng.uniform([-1, -1], [1, 1], size=(3, 2))
    radii = rng.uniform(0.1, 0.2, size=3)
    velocities = rng.uniform(-0.1, 0.1, size=(3, 2))
    for s, c, r, v in zip(spheres, centers, radii, velocities):
        assert s.center == pytest.approx(tuple(c)) and s.radius == pytest.approx(r)
        assert s.velocity == pytest.approx(tuple(v))
    other = load_scene(write(tmp_path, text.replace("seed = 1", "seed = 2"), "c.toml"))
    assert other.obstacles != a.obstacles


def test_random_spheres_single_radius_and_zero_count(tmp_path):
    p = load_scene(write(tmp_path, BASE + RANDOM.replace("radius = [0.1, 0.2]", "radius = 0.15")))
    assert all(s.radius == 0.15 for s in p.obstacles.spheres[1:])
    p = load_scene(write(tmp_path, BASE + RANDOM.replace("count = 3", "count = 0")))
    assert len(p.obstacles.spheres) == 1


def test_moving_boxes_and_partial_shapes(tmp_path):
    text = BASE + "[[obstacles.boxes]]\nlower = [-0.5]\nupper = [-0.4]\nvelocity = [0.01]\n"
    p = load_scene(write(tmp_path, text))
    box = p.obstacles.boxes[0]
    assert box.ndim == 1 and box.moving
    assert p.obstacles.contains(np.array([[-0.45, 0.9]]), t=0)[0]
    assert not p.obstacles.contains(np.array([[-0.45, 0.9]]), t=10)[0]


def test_every_objective_kind_loads(tmp_path):
    kinds = {
        "additive": 'kind = "additive"\nstate_weight = [1.0, 2.0]\ninput_weight = 0.1\nterminal_weight = 3\n'
                    "reference = [0.1, 0.2]\nstep_cost = 0.5",
        "stopped_additive": 'kind = "stopped_additive"\nstop_in_target = 0.9\nstop_elsewhere = 0.1\n'
                            "terminal_probability = 0.5",
        "expectation": 'kind = "expectation"\ndisturbances = [-0.1, 0.1]\nprobabilities = [0.25, 0.75]',
        "sqrt": 'kind = "sqrt"',
    }
    for kind, body in kinds.items():
        p = load_scene(write(tmp_path, BASE.replace('kind = "min_time"', body), f"{kind}.toml"))
        assert p.objective.kind == kind
    p = load_scene(write(tmp_path, BASE.replace('kind = "min_time"', kinds["additive"]), "x.toml"))
    assert p.objective.options["state_weight"] == [1.0, 2.0]
    assert p.objective.options["input_weight"] == 0.1


def test_linear_model(tmp_path):
    text = BASE.replace('model = "integrator"', 'model = "linear"\nA = [[1, 0.1], [0, 1]]\nB = [[0, 0], [0.1, 0]]')
    p = load_scene(write(tmp_path, text))
    assert p.dynamics.name == "linear" and p.dynamics.params[:4] == (1.0, 0.1, 0.0, 1.0)


def test_scene_from_dict():
    data = tomllib.loads(BASE)
    p = scene_from_dict(data, "in-memory.toml", horizon=3)
    assert p.horizon == 3
    data["states"]["points"] = [9, 1]
    with pytest.raises(SceneError, match=r"in-memory.toml: states.points\[1\]"):
        scene_from_dict(data, "in-memory.toml")


# ---- bundled scenes --------------------------------------------------------------------------------


def test_bundled_scenes_are_all_there():
    scenes = bundled_scenes()
    assert REQUIRED_SCENES <= set(scenes)
    assert all(p.parent == REPO / "scenes" for p in scenes.values())
    for entry in describe_bundled():
        assert entry.description and "\n" not in entry.description, entry.name


@pytest.mark.parametrize("name", sorted(p.stem for p in (REPO / "scenes").glob("*.toml")))
def test_bundled_scene_loads(name):
    p = load_scene(REPO / "scenes" / f"{name}.toml")
    assert p.name == name
    assert p.description
    assert p.starts, "every bundled scene has start states to roll out"
    for s in p.starts:
        assert not p.obstacles.contains(np.asarray(s), 0), f"start {s} is inside an obstacle"
        if p.objective.kind == "min_time":
            assert not p.target.contains(np.asarray(s), 0), f"start {s} is already in the target"


def test_dubins_is_the_papers_problem():
    p = load_scene(REPO / "scenes" / "dubins.toml")
    g = p.grid
    assert g.points == (60, 60, 60) and g.periodic == (False, False, True) and g.clamped == (True, True, False)
    assert g.lower == (-1, -1, 0) and g.upper == pytest.approx((1, 1, 2 * math.pi))
    assert p.input_count == 100 and p.inputs.min() == -1 and p.inputs.max() == 1
    assert p.dynamics.params == pytest.approx((0.1, 1 / 6))
    assert len(p.obstacles.spheres) == 15 and all(s.ndim == 2 for s in p.obstacles.spheres)
    box = p.target.boxes[0]
    assert box.lower == (0.5, -1) and box.upper == (1, -0.5)
    np.testing.assert_allclose(p.starts, [(-0.8, 1, -0.55 * math.pi), (0.275, 0.25, 0.75 * math.pi),
                                          (-0.2, 0.95, 0.5 * math.pi)])
    assert p.horizon == 50 and p.objective.kind == "min_time"


def test_point_mass_scenes():
    still = load_scene(REPO / "scenes" / "point_mass.toml")
    moving = load_scene(REPO / "scenes" / "point_mass_moving.toml")
    for p in (still, moving):
        assert p.grid.points == (40, 40, 40) and p.input_count == 125
        assert len(p.obstacles.spheres) == 35 and len(p.starts) == 4
        assert p.target.boxes[0].lower == (0.5, -1, -1) and p.target.boxes[0].upper == (1, -0.5, -0.5)
        assert p.inputs.min() == pytest.approx(-0.05) and p.inputs.max() == pytest.approx(0.05)
    assert not still.obstacles.moving and moving.obstacles.moving
    for a, b in zip(still.obstacles.spheres, moving.obstacles.spheres):
        assert a.center == b.center and a.radius == b.radius


@pytest.mark.parametrize("name, points", [("invariant_set", (5, 5)), ("invariant_set_fine", (201, 201))])
def test_invariant_set_constraint_is_the_papers_g(name, points):
    p = load_scene(REPO / "scenes" / f"{name}.toml")
    assert p.grid.points == points and p.horizon == 4 and p.objective.kind == "max"
    assert p.inputs.min() == pytest.approx(-0.1) and p.inputs.max() == pytest.approx(0.1)
    x = np.random.default_rng(0).uniform(-1, 1, size=(50, 2))
    for t in range(5):
        paper = (x[:, 0] - (t - 1) / 4) ** 2 + (x[:, 1] - (t + 1) / 4) ** 2 - 1.5
        np.testing.assert_allclose(p.keep_in.keep_in_value(x, t), paper, atol=1e-12)


def test_resolve_scene_by_name_and_path(tmp_path):
    assert resolve_scene("dubins") == bundled_scenes()["dubins"]
    assert resolve_scene("dubins.toml") == bundled_scenes()["dubins"]
    path = write(tmp_path, BASE)
    assert resolve_scene(str(path)) == path
    with pytest.raises(SceneError, match="no bundled scene of that name"):
        resolve_scene("no_such_scene")
    with pytest.raises(SceneError, match="no such file"):
        resolve_scene(str(tmp_path / "sub" / "x.toml"))
