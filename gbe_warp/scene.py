"""Scene files: TOML (read with `tomllib`) turned into a validated `Problem`.

Every mistake becomes a `SceneError(path, key, reason)` naming the file, the dotted key
(`obstacles.spheres[2].radius`, list entries counted from 0) and what was expected. Scene files
are data only: nothing in them is executed. The keys are documented in docs/scenes.md."""

from __future__ import annotations

import difflib
import math
import re
try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]
from pathlib import Path
from typing import Any

import numpy as np

from . import dynamics as _dynamics
from . import objectives as _objectives
from .errors import ProblemError, SceneError
from .grid import MAX_STATE_DIM, Grid
from .problem import MAX_INPUTS, Problem, input_grid
from .regions import Box, Region, Sphere

TOP_KEYS = ("name", "description", "horizon", "dynamics", "states", "inputs", "objective", "target",
            "obstacles", "constraints", "rollouts")
MODEL_PARAMS = {"dubins": ("speed", "wheelbase"), "integrator": (), "switched": (), "linear": ("A", "B")}
MODEL_STATE_DIM = {"dubins": 3, "switched": 2}
_QUADRATIC = ("step_cost", "state_weight", "input_weight", "terminal_weight", "reference")
OBJECTIVE_OPTIONS = {
    "min_time": (),
    "max": (),
    "sqrt": (),
    "additive": _QUADRATIC,
    "stopped_additive": _QUADRATIC + ("stop_in_target", "stop_elsewhere", "terminal_probability"),
    "expectation": _QUADRATIC + ("disturbances", "probabilities"),
}
_PI_NUMBER = re.compile(
    r"^\s*(?P<sign>[+-])?\s*(?P<coef>(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?)?\s*\*?\s*pi\s*(/\s*(?P<div>\d+(\.\d*)?))?\s*$"
)


def load_scene(path, horizon: int | None = None) -> Problem:
    """Read and validate the scene file at `path`; `horizon` overrides the file's horizon."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise SceneError(path, "", "no such file") from None
    except IsADirectoryError:
        raise SceneError(path, "", "is a folder; expected a .toml scene file") from None
    except OSError as exc:
        raise SceneError(path, "", f"cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise SceneError(path, "", f"is not UTF-8 text ({exc.reason})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(path, "", f"invalid TOML: {_toml_message(exc)}") from None
    return scene_from_dict(data, path, horizon=horizon)


def scene_from_dict(data: dict, path="<scene>", horizon: int | None = None) -> Problem:
    """Build a `Problem` from already-parsed scene data (what `tomllib` returns)."""
    return _SceneReader(Path(path) if not isinstance(path, Path) else path).problem(data, horizon)


def _toml_message(exc: tomllib.TOMLDecodeError) -> str:
    """'Invalid value (at line 3, column 9)' -> 'line 3, column 9: invalid value'."""
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else "syntax error"
    m = re.match(r"^(.*?)\s*\(at line (\d+), column (\d+)\)$", msg)
    if m:
        reason = m.group(1)
        return f"line {m.group(2)}, column {m.group(3)}: {reason[:1].lower() + reason[1:]}"
    m = re.match(r"^(.*?)\s*\(at end of document\)$", msg)
    if m:
        return f"at the end of the file: {m.group(1)[:1].lower() + m.group(1)[1:]}"
    return msg


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return f"{type(value).__name__} {value!r}"


def _axes_text(k: int, word: str = "axis") -> str:
    """'1 axis', '3 axes', '1 input axis', '2 input axes'."""
    return f"{k} {word}" if k == 1 else f"{k} {word[:-2]}es"


class _SceneReader:
    """Checks one scene's data key by key; `fail` raises the one-line SceneError."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, reason: str):
        raise SceneError(self.path, key, reason)

    # ---- generic checks ------------------------------------------------------------------

    def table(self, value: Any, key: str, allowed, required=()) -> dict:
        if not isinstance(value, dict):
            self.fail(key, f"expected a table ([{key}]), got {_describe(value)}")
        for k in value:
            if k not in allowed:
                self.unknown(k, f"{key}.{k}" if key else k, allowed)
        for k in required:
            if k not in value:
                self.fail(f"{key}.{k}" if key else k, "missing")
        return value

    def unknown(self, name: str, key: str, allowed) -> None:
        close = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.6)
        if close:
            self.fail(key, f"unknown key; did you mean {close[0]!r}?")
        valid = ", ".join(allowed) if allowed else "none"
        self.fail(key, f"unknown key; valid keys here: {valid}")

    def table_list(self, value: Any, key: str) -> list:
        """An array of tables ([[key]]); a single table is accepted as a list of one."""
        if isinstance(value, dict):
            return [value]
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            self.fail(key, f"expected an array of tables ([[{key}]]), got {_describe(value)}")
        return value

    def number(self, value: Any, key: str, minimum: float | None = None, positive: bool = False) -> float:
        x = self._to_float(value)
        if x is None:
            self.fail(key, f"expected a number, got {_describe(value)}")
        if not math.isfinite(x):
            self.fail(key, f"must be a finite number, got {value}")
        if positive and not x > 0:
            self.fail(key, f"must be positive, got {_fmt(x)}")
        if minimum is not None and x < minimum:
            self.fail(key, f"must be at least {_fmt(minimum)}, got {_fmt(x)}")
        return x

    @staticmethod
    def _to_float(value: Any) -> float | None:
        if isinstance(value, bool):
            return None
        if isinstance(value, (int, float)):
            return float(value)
        if isinstance(value, str):
            m = _PI_NUMBER.match(value)
            if m:
                coef = float(m.group("coef")) if m.group("coef") else 1.0
                div = float(m.group("div")) if m.group("div") else 1.0
                if div == 0:
                    return None
                sign = -1.0 if m.group("sign") == "-" else 1.0
                return sign * coef * math.pi / div
        return None

    def integer(self, value: Any, key: str, minimum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
            isinstance(value, float) and not value.is_integer()
        ):
            self.fail(key, f"expected a whole number, got {_describe(value)}")
        k = int(value)
        if minimum is not None and k < minimum:
            self.fail(key, f"must be at least {minimum}, got {k}")
        return k

    def numbers(self, value: Any, key: str, length: int | None = None, what: str = "numbers",
                allow_scalar: bool = False) -> list[float]:
        if allow_scalar and not isinstance(value, list) and length is not None:
            return [self.number(value, key)] * length
        if not isinstance(value, list):
            expect = f"a list of {length} {what}" if length else f"a list of {what}"
            self.fail(key, f"expected {expect}, got {_describe(value)}")
        if len(value) == 0:
            self.fail(key, "must not be empty")
        out = [self.number(v, f"{key}[{i}]") for i, v in enumerate(value)]
        if length is not None and len(out) != length:
            self.fail(key, f"has {_many(len(out), 'entry', 'entries')}; expected {length} {what}")
        return out

    def flags(self, value: Any, key: str, length: int) -> list[bool]:
        if isinstance(value, bool):
            return [value] * length
        if not isinstance(value, list) or not all(isinstance(v, bool) for v in value):
            self.fail(key, f"expected true/false or a list of {length} of them, got {_describe(value)}")
        if len(value) != length:
            self.fail(key, f"has {_many(len(value), 'entry', 'entries')} but states.lower has {length}")
        return list(value)

    def counts(self, value: Any, key: str, length: int, minimum: int) -> list[int]:
        if not isinstance(value, list):
            return [self.integer(value, key, minimum)] * length
        if len(value) != length:
            self.fail(key, f"has {_many(len(value), 'entry', 'entries')}; expected {length} (one per axis)")
        return [self.integer(v, f"{key}[{i}]", minimum) for i, v in enumerate(value)]

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            self.fail(key, f"expected a string, got {_describe(value)}")
        return value

    def choice(self, value: Any, key: str, options) -> str:
        name = self.string(value, key)
        if name not in options:
            close = difflib.get_close_matches(name, list(options), n=1, cutoff=0.6)
            hint = f"did you mean {close[0]!r}? " if close else ""
            self.fail(key, f"unknown {key.rsplit('.', 1)[-1]} {name!r}; {hint}expected one of {', '.join(options)}")
        return name

    def matrix(self, value: Any, key: str, rows: int, cols: int | None, column_ok: bool = False) -> np.ndarray:
        if column_ok and isinstance(value, list) and value and not any(isinstance(v, list) for v in value):
            flat = self.numbers(value, key)
            if len(flat) != rows:
                self.fail(key, f"has {_many(len(flat), 'entry', 'entries')}; expected {rows} (one per state axis)")
            return np.asarray(flat, dtype=np.float64)[:, None]
        if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
            self.fail(key, f"expected a matrix as a list of rows, e.g. [[1, 0], [0, 1]], got {_describe(value)}")
        if len(value) != rows:
            self.fail(key, f"has {_many(len(value), 'row', 'rows')}; expected {rows} (one per state axis)")
        out = [self.numbers(r, f"{key}[{i}]") for i, r in enumerate(value)]
        width = cols if cols is not None else len(out[0])
        for i, r in enumerate(out):
            if len(r) != width:
                self.fail(f"{key}[{i}]", f"has {_many(len(r), 'entry', 'entries')}; expected {width}")
        return np.asarray(out, dtype=np.float64)

    def bounds(self, lower: list[float], upper: list[float], key: str, strict: bool = True) -> None:
        for k, (lo, hi) in enumerate(zip(lower, upper)):
            if (lo >= hi) if strict else (lo > hi):
                rel = "below" if strict else "at most"
                self.fail(f"{key}.upper", f"axis {k}: lower {_fmt(lo)} must be {rel} upper {_fmt(hi)}")

    # ---- sections --------------------------------------------------------------------------

    def problem(self, data: dict, horizon_override: int | None) -> Problem:
        self.table(data, "", TOP_KEYS)
        for key in ("dynamics", "states", "inputs", "objective"):
            if key not in data:
                self.fail(key, f"missing; add a [{key}] table (see docs/scenes.md)")
        name = self.string(data.get("name", self.path.stem), "name")
        description = self.string(data.get("description", ""), "description")
        if horizon_override is not None:
            horizon = self.integer(horizon_override, "horizon (override)", 1)
        elif "horizon" not in data:
            self.fail("horizon", "missing; expected a whole number of time steps, e.g. horizon = 50")
        else:
            horizon = self.integer(data["horizon"], "horizon", 1)

        model = self.model_name(data["dynamics"])
        grid = self.states(data["states"], model)
        n = grid.ndim
        dynamics = self.dynamics(data["dynamics"], model, n)
        inputs = self.inputs(data["inputs"], dynamics.input_dim, model)
        objective = self.objective(data["objective"], n, dynamics.input_dim)

        target = self.region(data.get("target", {}), "target", n, ("boxes", "spheres"))
        obstacles = self.region(data.get("obstacles", {}), "obstacles", n, ("boxes", "spheres", "random_spheres"))
        keep_in = self.region(data.get("constraints", {}), "constraints", n, ("spheres",))
        if objective.kind == "min_time" and not target:
            self.fail("target", "objective 'min_time' needs a target: add [[target.boxes]] or [[target.spheres]]")
        if objective.kind == "max" and not keep_in.spheres:
            self.fail("constraints.spheres", "objective 'max' needs keep-in sets: add [[constraints.spheres]]")
        starts = self.rollouts(data.get("rollouts", []), n)
        try:
            return Problem(grid=grid, inputs=inputs, dynamics=dynamics, objective=objective, horizon=horizon,
                           obstacles=obstacles, target=target, keep_in=keep_in, starts=starts,
                           name=name, description=description)
        except ProblemError as exc:
            self.fail(exc.key, exc.reason)

    def model_name(self, section: Any) -> str:
        if not isinstance(section, dict):
            self.fail("dynamics", f"expected a table ([dynamics]), got {_describe(section)}")
        if "model" not in section:
            self.fail("dynamics.model", f"missing; expected one of {', '.join(MODEL_PARAMS)}")
        return self.choice(section["model"], "dynamics.model", tuple(MODEL_PARAMS))

    def states(self, section: Any, model: str) -> Grid:
        s = self.table(section, "states", ("lower", "upper", "points", "periodic", "clamp"),
                       ("lower", "upper", "points"))
        lower = self.numbers(s["lower"], "states.lower")
        n = len(lower)
        if n > MAX_STATE_DIM:
            self.fail("states.lower", f"has {n} axes; at most {MAX_STATE_DIM} are supported")
        want = MODEL_STATE_DIM.get(model)
        if want is not None and n != want:
            self.fail("states.lower", f"has {_axes_text(n)} but model {model!r} "
                                      f"has {want} state axes")
        upper = self.numbers(s["upper"], "states.upper")
        if len(upper) != n:
            self.fail("states.upper", f"has {_many(len(upper), 'entry', 'entries')} but states.lower has {n}")
        self.bounds(lower, upper, "states")
        points = self.counts(s["points"], "states.points", n, 2)
        periodic = self.flags(s.get("periodic", False), "states.periodic", n)
        clamp = self.flags(s.get("clamp", False), "states.clamp", n)
        for k in range(n):
            if periodic[k] and clamp[k]:
                self.fail("states.clamp", f"axis {k} is periodic; a periodic axis cannot also be clamped")
        try:
            return Grid(tuple(lower), tuple(upper), tuple(points), tuple(periodic), tuple(clamp))
        except ProblemError as exc:
            self.fail(exc.key, exc.reason)

    def dynamics(self, section: dict, model: str, n: int):
        self.table(section, "dynamics", ("model",) + MODEL_PARAMS[model])
        try:
            if model == "dubins":
                speed = self.number(section.get("speed", 0.1), "dynamics.speed")
                wheelbase = self.number(section.get("wheelbase", 1.0 / 6.0), "dynamics.wheelbase", positive=True)
                return _dynamics.dubins(speed, wheelbase)
            if model == "switched":
                return _dynamics.switched()
            if model == "integrator":
                if n > 3:
                    self.fail("states.lower", f"model 'integrator' takes one input per state axis and inputs "
                                              f"have at most 3 axes; the state has {n} (use model 'linear')")
                return _dynamics.integrator(n)
            for key in ("A", "B"):
                if key not in section:
                    self.fail(f"dynamics.{key}", "missing; model 'linear' needs A (n×n) and B (n×m): x' = A x + B u")
            A = self.matrix(section["A"], "dynamics.A", n, n)
            B = self.matrix(section["B"], "dynamics.B", n, None, column_ok=True)
            if not 1 <= B.shape[1] <= 3:
                self.fail("dynamics.B", f"has {_many(B.shape[1], 'column', 'columns')}; inputs have 1 to 3 axes")
            return _dynamics.linear(A, B)
        except ProblemError as exc:
            self.fail(exc.key, exc.reason)

    def inputs(self, section: Any, m: int, model: str) -> np.ndarray:
        s = self.table(section, "inputs", ("lower", "upper", "points", "values"))
        what = f"model {model!r} takes {_axes_text(m, 'input axis')}"
        if "values" in s:
            for k in ("lower", "upper", "points"):
                if k in s:
                    self.fail(f"inputs.{k}", "give either values or lower/upper/points, not both")
            rows = s["values"]
            if not isinstance(rows, list) or not rows:
                self.fail("inputs.values", f"expected a non-empty list of inputs, got {_describe(rows)}")
            if all(not isinstance(r, list) for r in rows):
                if m != 1:
                    self.fail("inputs.values", f"{what}; write each input as a list of {m} numbers")
                values = [[v] for v in self.numbers(rows, "inputs.values")]
            else:
                values = []
                for i, r in enumerate(rows):
                    if not isinstance(r, list):
                        self.fail(f"inputs.values[{i}]", f"expected a list of {m} numbers, got {_describe(r)}")
                    row = self.numbers(r, f"inputs.values[{i}]")
                    if len(row) != m:
                        self.fail(f"inputs.values[{i}]", f"has {_many(len(row), 'entry', 'entries')} but {what}")
                    values.append(row)
            if len(values) > MAX_INPUTS:
                self.fail("inputs.values", f"has {len(values)} inputs; at most {MAX_INPUTS} are supported")
            return np.asarray(values, dtype=np.float64)
        for k in ("lower", "upper", "points"):
            if k not in s:
                self.fail(f"inputs.{k}", "missing; give lower, upper and points (a grid) or values (a list)")
        bounds = {}
        for k in ("lower", "upper"):
            value = s[k]
            if m == 1 and not isinstance(value, list):
                value = [value]
            bounds[k] = self.numbers(value, f"inputs.{k}")
            if len(bounds[k]) != m:
                self.fail(f"inputs.{k}", f"has {_many(len(bounds[k]), 'entry', 'entries')} but {what}")
        lower, upper = bounds["lower"], bounds["upper"]
        points = self.counts(s["points"], "inputs.points", m, 1)
        for k in range(m):
            if points[k] > 1 and lower[k] >= upper[k]:
                self.fail("inputs.upper", f"axis {k}: lower {_fmt(lower[k])} must be below upper {_fmt(upper[k])}")
            if points[k] == 1 and lower[k] > upper[k]:
                self.fail("inputs.upper", f"axis {k}: lower {_fmt(lower[k])} is above upper {_fmt(upper[k])}")
        total = int(np.prod(points))
        if total > MAX_INPUTS:
            self.fail("inputs.points", f"makes {total} inputs; at most {MAX_INPUTS} are supported")
        try:
            return input_grid(lower, upper, points)
        except ProblemError as exc:
            self.fail(exc.key, exc.reason)

    def objective(self, section: Any, n: int, m: int):
        if not isinstance(section, dict):
            self.fail("objective", f"expected a table ([objective]), got {_describe(section)}")
        if "kind" not in section:
            self.fail("objective.kind", f"missing; expected one of {', '.join(OBJECTIVE_OPTIONS)}")
        kind = self.choice(section["kind"], "objective.kind", tuple(OBJECTIVE_OPTIONS))
        allowed = OBJECTIVE_OPTIONS[kind]
        self.table(section, "objective", ("kind",) + allowed)
        options: dict[str, Any] = {}
        sizes = {"state_weight": n, "terminal_weight": n, "reference": n, "input_weight": m}
        for key in allowed:
            if key not in section:
                continue
            full = f"objective.{key}"
            value = section[key]
            if key in sizes:
                size = sizes[key]
                if isinstance(value, list):
                    vals = self.numbers(value, full)
                    if len(vals) not in (1, size):
                        self.fail(full, f"has {_many(len(vals), 'entry', 'entries')}; "
                                        f"expected one number or {size} (one per axis)")
                    options[key] = vals
                else:
                    options[key] = self.number(value, full)
            elif key in ("disturbances", "probabilities"):
                options[key] = self.numbers(value, full, allow_scalar=True, length=1) if not isinstance(
                    value, list) else self.numbers(value, full)
            elif key in ("stop_in_target", "stop_elsewhere", "terminal_probability"):
                p = self.number(value, full)
                if not 0.0 <= p <= 1.0:
                    self.fail(full, f"must be a probability in [0, 1], got {_fmt(p)}")
                options[key] = p
            else:
                options[key] = self.number(value, full)
        if kind == "expectation":
            w = options.get("disturbances", [0.0])
            if "probabilities" in options:
                p = options["probabilities"]
                if len(p) != len(w):
                    self.fail("objective.probabilities",
                              f"has {_many(len(p), 'entry', 'entries')} but there are {len(w)} disturbances")
                if any(v < 0 for v in p) or abs(sum(p) - 1.0) > 1e-6:
                    self.fail("objective.probabilities", f"must be non-negative and sum to 1, got sum {sum(p):g}")
        try:
            return _objectives.Objective(kind, options)
        except ProblemError as exc:
            self.fail(exc.key, exc.reason)

    def region(self, section: Any, key: str, n: int, kinds) -> Region:
        s = self.table(section, key, kinds)
        spheres: list[Sphere] = []
        boxes: list[Box] = []
        for i, item in enumerate(self.table_list(s.get("spheres", []), f"{key}.spheres")):
            spheres.append(self.sphere(item, f"{key}.spheres[{i}]", n))
        for i, item in enumerate(self.table_list(s.get("random_spheres", []), f"{key}.random_spheres")):
            spheres.extend(self.random_spheres(item, f"{key}.random_spheres[{i}]", n))
        for i, item in enumerate(self.table_list(s.get("boxes", []), f"{key}.boxes")):
            boxes.append(self.box(item, f"{key}.boxes[{i}]", n))
        return Region(tuple(spheres), tuple(boxes))

    def _axes(self, values: list[float], key: str, n: int) -> None:
        if len(values) > n:
            self.fail(key, f"has {_many(len(values), 'coordinate', 'coordinates')} but the state has {n} axes")

    def _velocity(self, item: dict, key: str, k: int, ref: str) -> list[float] | None:
        if "velocity" not in item:
            return None
        v = self.numbers(item["velocity"], f"{key}.velocity")
        if len(v) != k:
            self.fail(f"{key}.velocity",
                      f"has {_many(len(v), 'entry', 'entries')} but {ref} has {k} (one velocity per coordinate)")
        return v

    def sphere(self, item: dict, key: str, n: int) -> Sphere:
        self.table(item, key, ("center", "radius", "velocity"), ("center", "radius"))
        center = self.numbers(item["center"], f"{key}.center")
        self._axes(center, f"{key}.center", n)
        radius = self.number(item["radius"], f"{key}.radius", minimum=0.0)
        velocity = self._velocity(item, key, len(center), "center")
        return Sphere(tuple(center), radius, None if velocity is None else tuple(velocity))

    def box(self, item: dict, key: str, n: int) -> Box:
        self.table(item, key, ("lower", "upper", "velocity"), ("lower", "upper"))
        lower = self.numbers(item["lower"], f"{key}.lower")
        self._axes(lower, f"{key}.lower", n)
        upper = self.numbers(item["upper"], f"{key}.upper")
        if len(upper) != len(lower):
            self.fail(f"{key}.upper", f"has {_many(len(upper), 'entry', 'entries')} but lower has {len(lower)}")
        self.bounds(lower, upper, key)
        velocity = self._velocity(item, key, len(lower), "lower")
        return Box(tuple(lower), tuple(upper), None if velocity is None else tuple(velocity))

    def random_spheres(self, item: dict, key: str, n: int) -> list[Sphere]:
        """`count` spheres drawn with numpy's default_rng(seed): centres uniform in [lower, upper]
        (one row per sphere), then radii uniform in [radius[0], radius[1]], then (if given) each
        velocity coordinate uniform in [velocity[0], velocity[1]]."""
        self.table(item, key, ("count", "seed", "radius", "lower", "upper", "velocity"),
                   ("count", "seed", "radius", "lower", "upper"))
        count = self.integer(item["count"], f"{key}.count", 0)
        seed = self.integer(item["seed"], f"{key}.seed", 0)
        radius = self.numbers(item["radius"], f"{key}.radius", length=2, what="numbers [min, max]",
                              allow_scalar=True)
        if radius[0] < 0:
            self.fail(f"{key}.radius", f"radii must be non-negative, got minimum {_fmt(radius[0])}")
        if radius[0] > radius[1]:
            self.fail(f"{key}.radius",
                      f"expected [min, max] with min <= max, got [{_fmt(radius[0])}, {_fmt(radius[1])}]")
        lower = self.numbers(item["lower"], f"{key}.lower")
        self._axes(lower, f"{key}.lower", n)
        upper = self.numbers(item["upper"], f"{key}.upper")
        if len(upper) != len(lower):
            self.fail(f"{key}.upper", f"has {_many(len(upper), 'entry', 'entries')} but lower has {len(lower)}")
        self.bounds(lower, upper, key, strict=False)
        velocity = None
        if "velocity" in item:
            velocity = self.numbers(item["velocity"], f"{key}.velocity", length=2, what="numbers [min, max]",
                                    allow_scalar=True)
            if velocity[0] > velocity[1]:
                self.fail(f"{key}.velocity", f"expected [min, max] with min <= max, got "
                                             f"[{_fmt(velocity[0])}, {_fmt(velocity[1])}]")
        rng = np.random.default_rng(seed)
        k = len(lower)
        centers = rng.uniform(lower, upper, size=(count, k))
        radii = rng.uniform(radius[0], radius[1], size=count)
        velocities = rng.uniform(velocity[0], velocity[1], size=(count, k)) if velocity is not None else None
        return [
            Sphere(tuple(centers[j]), float(radii[j]), None if velocities is None else tuple(velocities[j]))
            for j in range(count)
        ]

    def rollouts(self, value: Any, n: int) -> tuple[tuple[float, ...], ...]:
        starts = []
        for i, item in enumerate(self.table_list(value, "rollouts")):
            key = f"rollouts[{i}]"
            self.table(item, key, ("start",), ("start",))
            start = self.numbers(item["start"], f"{key}.start")
            if len(start) != n:
                self.fail(f"{key}.start", f"has {_many(len(start), 'coordinate', 'coordinates')} but the state has {n}")
            starts.append(tuple(start))
        return tuple(starts)


def _many(k: int, one: str, many: str) -> str:
    return f"{k} {one if k == 1 else many}"


def _fmt(x: float) -> str:
    return f"{x:g}"
