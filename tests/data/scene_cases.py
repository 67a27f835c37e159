"""A small valid scene and the mistakes a user can make in it, shared by test_scene and test_cli.

Each case: (id, the scene text, the dotted key the error must name, words the reason must contain)."""

BASE = """\
name = "tiny"
description = "a tiny test scene"
horizon = 5

[dynamics]
model = "integrator"

[states]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
points = [9, 9]

[inputs]
lower = [-0.25, -0.25]
upper = [0.25, 0.25]
points = [3, 3]

[objective]
kind = "min_time"

[[target.boxes]]
lower = [0.5, 0.5]
upper = [1.0, 1.0]

[[obstacles.spheres]]
center = [0.0, 0.0]
radius = 0.3

[[rollouts]]
start = [-0.25, 0.75]
"""

RANDOM = """
[[obstacles.random_spheres]]
count = 3
seed = 1
radius = [0.1, 0.2]
lower = [-1.0, -1.0]
upper = [1.0, 1.0]
"""


def edit(old: str, new: str, text: str = BASE) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def drop(block: str, text: str = BASE) -> str:
    return edit(block, "", text)


STATES_UPPER = "upper = [1.0, 1.0]\npoints = [9, 9]"
INPUTS_BLOCK = "[inputs]\nlower = [-0.25, -0.25]\nupper = [0.25, 0.25]\npoints = [3, 3]\n"
TARGET_BLOCK = "[[target.boxes]]\nlower = [0.5, 0.5]\nupper = [1.0, 1.0]\n"

BAD_SCENES = [
    ("toml-syntax", edit("points = [9, 9]", "points = [9, 9"), "", "invalid TOML: line 13"),
    ("toml-duplicate-key", edit("horizon = 5", "horizon = 5\nhorizon = 6"), "", "line 4"),
    ("missing-dynamics", drop('[dynamics]\nmodel = "integrator"\n'), "dynamics", "missing"),
    ("missing-horizon", drop("horizon = 5\n"), "horizon", "missing"),
    ("missing-points", drop("points = [9, 9]\n"), "states.points", "missing"),
    ("missing-model", drop('model = "integrator"\n'), "dynamics.model", "missing"),
    ("missing-objective-kind", drop('kind = "min_time"\n'), "objective.kind", "missing"),
    ("unknown-top-key", "horizn = 3\n" + BASE, "horizn", "did you mean 'horizon'"),
    ("unknown-sphere-key", edit("radius = 0.3", "radius = 0.3\nradiuss = 1"), "obstacles.spheres[0].radiuss",
     "did you mean 'radius'"),
    ("unknown-states-key", edit("points = [9, 9]", "points = [9, 9]\nperiodc = [false, false]"),
     "states.periodc", "did you mean 'periodic'"),
    ("unknown-section", BASE + "[[obstacles.cubes]]\nlower = [0, 0]\nupper = [1, 1]\n", "obstacles.cubes",
     "unknown key"),
    ("constraints-random", BASE + "[[constraints.random_spheres]]\ncount = 1\n", "constraints.random_spheres",
     "unknown key"),
    ("param-for-other-model", edit('model = "integrator"', 'model = "integrator"\nspeed = 0.1'),
     "dynamics.speed", "valid keys here: model"),
    ("option-for-other-objective", edit('kind = "min_time"', 'kind = "min_time"\nstep_cost = 1.0'),
     "objective.step_cost", "unknown key"),
    ("unknown-model", edit('model = "integrator"', 'model = "integrater"'), "dynamics.model",
     "did you mean 'integrator'"),
    ("unknown-objective", edit('kind = "min_time"', 'kind = "mintime"'), "objective.kind",
     "did you mean 'min_time'"),
    ("model-not-string", edit('model = "integrator"', "model = 3"), "dynamics.model", "expected a string"),
    ("horizon-string", edit("horizon = 5", 'horizon = "five"'), "horizon", "whole number"),
    ("horizon-fraction", edit("horizon = 5", "horizon = 2.5"), "horizon", "whole number"),
    ("horizon-zero", edit("horizon = 5", "horizon = 0"), "horizon", "at least 1"),
    ("states-not-table", edit("[states]\nlower = [-1.0, -1.0]\n" + STATES_UPPER + "\n",
                              "").replace("horizon = 5", "horizon = 5\nstates = 3"),
     "states", "expected a table"),
    ("points-zero", edit("points = [9, 9]", "points = [9, 0]"), "states.points[1]", "at least 2"),
    ("points-fraction", edit("points = [9, 9]", "points = [9, 4.5]"), "states.points[1]", "whole number"),
    ("input-points-negative", edit("points = [3, 3]", "points = [3, -1]"), "inputs.points[1]", "at least 1"),
    ("states-lower-not-below-upper", edit(STATES_UPPER, "upper = [1.0, -1.0]\npoints = [9, 9]"), "states.upper",
     "axis 1"),
    ("states-upper-length", edit(STATES_UPPER, "upper = [1.0, 1.0, 1.0]\npoints = [9, 9]"), "states.upper",
     "has 3 entries"),
    ("states-points-length", edit("points = [9, 9]", "points = [9, 9, 9]"), "states.points", "one per axis"),
    ("states-lower-number", edit("lower = [-1.0, -1.0]", 'lower = [-1.0, "a"]'), "states.lower[1]",
     "expected a number"),
    ("states-lower-scalar", edit("lower = [-1.0, -1.0]", "lower = -1.0"), "states.lower", "expected a list"),
    ("too-many-axes", edit("lower = [-1.0, -1.0]\n" + STATES_UPPER,
                           "lower = [-1, -1, -1, -1, -1, -1, -1, -1, -1]\nupper = [1, 1, 1, 1, 1, 1, 1, 1, 1]\n"
                           "points = 3"),
     "states.lower", "at most 8"),
    ("integrator-5d", edit("lower = [-1.0, -1.0]\n" + STATES_UPPER,
                           "lower = [-1, -1, -1, -1, -1]\nupper = [1, 1, 1, 1, 1]\npoints = 3"), "states.lower",
     "model 'linear'"),
    ("periodic-type", edit("points = [9, 9]", 'points = [9, 9]\nperiodic = "yes"'), "states.periodic",
     "true/false"),
    ("periodic-and-clamp", edit("points = [9, 9]", "points = [9, 9]\nperiodic = [true, false]\nclamp = [true, false]"),
     "states.clamp", "periodic"),
    ("inputs-dim", edit("lower = [-0.25, -0.25]", "lower = [-0.25]"), "inputs.lower", "2 input axes"),
    ("inputs-lower-not-below-upper", edit("upper = [0.25, 0.25]", "upper = [0.25, -0.25]"), "inputs.upper",
     "axis 1"),
    ("inputs-too-many", edit("points = [3, 3]", "points = [300, 300]"), "inputs.points", "at most 65535"),
    ("inputs-values-and-grid", edit("points = [3, 3]", "points = [3, 3]\nvalues = [[0, 0]]"), "inputs.lower",
     "not both"),
    ("inputs-values-width", edit(INPUTS_BLOCK, "[inputs]\nvalues = [[0, 0], [0.1]]\n"), "inputs.values[1]",
     "has 1 entry but"),
    ("inputs-values-flat-2d", edit(INPUTS_BLOCK, "[inputs]\nvalues = [0, 0.1]\n"), "inputs.values[0]",
     "takes 2 input axes"),
    ("inputs-missing", edit(INPUTS_BLOCK, "[inputs]\nlower = [-0.25, -0.25]\n"), "inputs.upper", "missing"),
    ("center-dim", edit("center = [0.0, 0.0]", "center = [0.0, 0.0, 0.0]"), "obstacles.spheres[0].center",
     "3 coordinates"),
    ("velocity-dim", edit("radius = 0.3", "radius = 0.3\nvelocity = [0.1]"), "obstacles.spheres[0].velocity",
     "center has 2"),
    ("negative-radius", edit("radius = 0.3", "radius = -0.3"), "obstacles.spheres[0].radius", "non-negative"),
    ("radius-string", edit("radius = 0.3", 'radius = "big"'), "obstacles.spheres[0].radius", "expected a number"),
    ("radius-bool", edit("radius = 0.3", "radius = true"), "obstacles.spheres[0].radius", "expected a number"),
    ("sphere-missing-center", edit("center = [0.0, 0.0]\n", ""), "obstacles.spheres[0].center", "missing"),
    ("second-sphere", BASE + "[[obstacles.spheres]]\ncenter = [0.5]\nradius = 0.1\n"
     "[[obstacles.spheres]]\ncenter = [0.5, 0.5]\nradius = -1\n", "obstacles.spheres[2].radius", "non-negative"),
    ("target-box-order", edit("lower = [0.5, 0.5]", "lower = [1.5, 0.5]"), "target.boxes[0].upper", "axis 0"),
    ("target-box-length", edit(TARGET_BLOCK, "[[target.boxes]]\nlower = [0.5, 0.5]\nupper = [1.0]\n"),
     "target.boxes[0].upper", "lower has 2"),
    ("target-sphere-key", BASE + "[[target.spheres]]\ncentre = [0.5, 0.5]\nradius = 0.1\n",
     "target.spheres[0].centre", "did you mean 'center'"),
    ("min-time-without-target", drop(TARGET_BLOCK), "target", "needs a target"),
    ("max-without-constraints", edit('kind = "min_time"', 'kind = "max"'), "constraints.spheres", "keep-in"),
    ("start-dim", edit("start = [-0.25, 0.75]", "start = [-0.25]"), "rollouts[0].start", "the state has 2"),
    ("start-unknown-key", edit("start = [-0.25, 0.75]", "start = [-0.25, 0.75]\nstop = 3"),
     "rollouts[0].stop", "valid keys here: start"),
    ("rollouts-not-tables", drop("[[rollouts]]\nstart = [-0.25, 0.75]\n").replace(
        "horizon = 5", "horizon = 5\nrollouts = [1, 2]"), "rollouts", "array of tables"),
    ("random-radius-order", BASE + RANDOM.replace("radius = [0.1, 0.2]", "radius = [0.3, 0.2]"),
     "obstacles.random_spheres[0].radius", "min <= max"),
    ("random-radius-negative", BASE + RANDOM.replace("radius = [0.1, 0.2]", "radius = [-0.1, 0.2]"),
     "obstacles.random_spheres[0].radius", "non-negative"),
    ("random-count-negative", BASE + RANDOM.replace("count = 3", "count = -3"),
     "obstacles.random_spheres[0].count", "at least 0"),
    ("random-missing-seed", BASE + RANDOM.replace("seed = 1\n", ""), "obstacles.random_spheres[0].seed", "missing"),
    ("random-region-dim", BASE + RANDOM.replace("upper = [1.0, 1.0]", "upper = [1.0]"),
     "obstacles.random_spheres[0].upper", "lower has 2"),
    ("random-velocity-order", BASE + RANDOM + "velocity = [0.1, -0.1]\n", "obstacles.random_spheres[0].velocity",
     "min <= max"),
    ("dubins-2d", edit('model = "integrator"', 'model = "dubins"'), "states.lower", "3 state axes"),
    ("dubins-wheelbase", edit('model = "integrator"', 'model = "dubins"\nwheelbase = 0').replace(
        "lower = [-1.0, -1.0]\n" + STATES_UPPER, "lower = [-1, -1, 0]\nupper = [1, 1, 6]\npoints = 5"),
     "dynamics.wheelbase", "positive"),
    ("linear-missing-A", edit('model = "integrator"', 'model = "linear"\nB = [[1, 0], [0, 1]]'), "dynamics.A",
     "missing"),
    ("linear-A-shape", edit('model = "integrator"', 'model = "linear"\nA = [[1, 0], [0, 1], [0, 0]]\n'
                                                    'B = [[1, 0], [0, 1]]'), "dynamics.A", "3 rows"),
    ("linear-B-rows", edit('model = "integrator"', 'model = "linear"\nA = [[1, 0], [0, 1]]\nB = [[1, 0]]'),
     "dynamics.B", "1 row;"),
    ("linear-inputs-dim", edit('model = "integrator"', 'model = "linear"\nA = [[1, 0], [0, 1]]\nB = [0, 1]'),
     "inputs.lower", "1 input axis"),
    ("stop-probability", edit('kind = "min_time"', 'kind = "stopped_additive"\nstop_in_target = 2.0'),
     "objective.stop_in_target", "probability"),
    ("expectation-probabilities", edit('kind = "min_time"', 'kind = "expectation"\ndisturbances = [-0.1, 0.1]\n'
                                                            'probabilities = [0.5, 0.6]'),
     "objective.probabilities", "sum to 1"),
    ("expectation-probability-count", edit('kind = "min_time"', 'kind = "expectation"\ndisturbances = [-0.1, 0.1]\n'
                                                                'probabilities = [1.0]'),
     "objective.probabilities", "2 disturbances"),
    ("reference-length", edit('kind = "min_time"', 'kind = "additive"\nreference = [1.0, 2.0, 3.0]'),
     "objective.reference", "one per axis"),
    ("objective-weight-type", edit('kind = "min_time"', 'kind = "additive"\nstate_weight = "heavy"'),
     "objective.state_weight", "expected a number"),
    ("name-type", edit('name = "tiny"', "name = 3"), "name", "expected a string"),
    # games and level sets
    ("disturbance-unread", BASE + "[disturbance]\nvalues = [0.1]\n", "disturbance", "neither model"),
    ("disturbance-mode", BASE + '[disturbance]\nvalues = [0.1]\nmode = "worse"\n', "disturbance.mode",
     "expected one of worst, expected"),
    ("disturbance-values-and-grid", BASE + "[disturbance]\nvalues = [0.1]\nlower = [0.0]\n", "disturbance.lower",
     "either values"),
    ("disturbance-unknown-key", BASE + "[disturbance]\nvalue = [0.1]\n", "disturbance.value", "did you mean 'values'"),
    ("disturbance-probabilities-worst", BASE + "[disturbance]\nvalues = [0.1, 0.2]\nprobabilities = [0.5, 0.5]\n",
     "disturbance.probabilities", "only with mode"),
    ("disturbance-probabilities-sum", BASE + '[disturbance]\nvalues = [0.1, 0.2]\nmode = "expected"\n'
     "probabilities = [0.5, 0.6]\n", "disturbance.probabilities", "sum to 1"),
    ("disturbance-points-zero", BASE + "[disturbance]\nlower = [0.0]\nupper = [1.0]\npoints = [0]\n",
     "disturbance.points[0]", "at least 1"),
    ("disturbance-empty", BASE + "[disturbance]\nvalues = []\n", "disturbance.values", "non-empty"),
    ("disturbance-missing-for-model", edit('model = "integrator"', 'model = "air3d"',
                                           edit("lower = [-1.0, -1.0]", "lower = [-1.0, -1.0, 0.0]",
                                                edit(STATES_UPPER, "upper = [1.0, 1.0, 1.0]\npoints = [9, 9, 5]",
                                                     edit("lower = [-0.25, -0.25]\nupper = [0.25, 0.25]\n"
                                                          "points = [3, 3]", "lower = [-1.0]\nupper = [1.0]\n"
                                                          "points = [3]")))).replace("start = [-0.25, 0.75]",
                                                                                      "start = [-0.25, 0.75, 0.5]"),
     "disturbance", "takes a disturbance"),
    ("avoid-without-obstacles", drop("[[obstacles.spheres]]\ncenter = [0.0, 0.0]\nradius = 0.3\n",
                                     edit('kind = "min_time"', 'kind = "avoid"')), "obstacles", "needs obstacles"),
]
