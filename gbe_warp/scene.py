"""Scene files: TOML (read with `tomllib`) turned into a validated `Problem`.

Every mistake becomes a `SceneError(path, key, reason)` naming the file, the dotted key
(`obstacles.spheres[2].radius`, list entries counted from 0) and what was expected. Scene files
are data only: nothing in them is executed. The keys are documented in docs/scenes.md."""

from __future__ import annotations

import difflib
import math
import os
import re
from contextlib import contextmanager
try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]
from pathlib import Path
from typing import Any

import numpy as np

from . import dynamics as _dynamics
from . import objectives as _objectives
from .disturbance import Disturbance, disturbance_grid
from .errors import ProblemError, SceneError
from .grid import Grid
from .problem import Convergence, Problem, input_grid
from .regions import Box, Polygon, Region, Sphere

#: Model parameters that are words, not numbers (a continuous model's integration method).
_TEXT_PARAMS = ("method",)
#: Random spheres one table may draw (each is tested at every next state it may meet).
MAX_RANDOM_SPHERES = 100_000
#: The largest scene file read: 100 000 listed spheres take about 6 MiB.
MAX_SCENE_BYTES = 64 << 20
TOP_KEYS = ("name", "description", "horizon", "convergence", "dynamics", "states", "inputs", "disturbance",
            "objective", "target", "obstacles", "constraints", "rollouts")
_PI_NUMBER = re.compile(
    r"^\s*(?P<sign>[+-])?\s*(?P<coef>(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?)?\s*\*?\s*pi\s*(/\s*(?P<div>\d+(\.\d*)?))?\s*$"
)


def load_scene(path, horizon: int | str | None = None) -> Problem:
    """Read and validate the scene file at `path`; `horizon` overrides the file's horizon (a whole
    number of steps, or "converge": the fixed point)."""
    if not isinstance(path, (str, os.PathLike)):
        raise ProblemError("path", f"expected a scene file's path (a str or a Path), got {type(path).__name__}")
    path = Path(path)
    if path.exists() and not path.is_file() and not path.is_dir():  # a pipe's open would wait for a writer
        raise SceneError(path, "", "is not a file (a device or a pipe); expected a .toml scene file")
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size > MAX_SCENE_BYTES:  # refused before the parser holds it all, several times over
                raise SceneError(path, "", f"is {size / 2**20:,.0f} MiB; a scene file is at most "
                                           f"{MAX_SCENE_BYTES >> 20} MiB (random_spheres or a mesh file "
                                           "describe large worlds)")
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
    except RecursionError:
        raise SceneError(path, "", "nests arrays or tables too deeply to be a scene") from None
    return scene_from_dict(data, path, horizon=horizon)


def scene_from_dict(data: dict, path="<scene>", horizon: int | str | None = None) -> Problem:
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


class _SceneReader:
    """Reads one scene's data key by key. What only a file reader knows is checked here: TOML
    types, unknown keys, "pi" numbers, and which dotted key a value sits at. What the values mean
    is checked by the domain (Grid, input_grid, the dynamics registry, Objective, the shapes,
    Problem): `checked` turns their ProblemError(key, reason) into this file's SceneError."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, reason: str):
        raise SceneError(self.path, key, reason)

    @contextmanager
    def checked(self, prefix: str = "", rename: dict[str, str] | None = None, scalars=()):
        """Re-raise the domain's ProblemError at the full scene key: `prefix` + its key (a shape's
        `radius` is `obstacles.spheres[2].radius`), its first part renamed by `rename`, and no axis
        index where the file gave one value for every axis (`scalars`)."""
        try:
            yield
        except ProblemError as exc:
            key = prefix + exc.key
            head = re.match(r"[^.\[]*", key).group()
            if rename and head in rename:
                key = rename[head] + key[len(head):]
            if re.sub(r"\[\d+\]$", "", key) in scalars:
                key = re.sub(r"\[\d+\]$", "", key)
            raise SceneError(self.path, key, exc.reason) from None

    # ---- TOML values -----------------------------------------------------------------------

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

    def number(self, value: Any, key: str) -> float:
        """A TOML number, or a multiple of pi written as a string ("3pi/4")."""
        x = self._to_float(value)
        if x is None:
            self.fail(key, f"expected a number, got {_describe(value)}")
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

    def finite(self, value: Any, key: str) -> float:
        x = self.number(value, key)
        if not math.isfinite(x):
            self.fail(key, f"must be a finite number, got {x}")
        return x

    def numbers(self, value: Any, key: str, read=None) -> list[float]:
        if not isinstance(value, list):
            self.fail(key, f"expected a list of numbers, got {_describe(value)}")
        return [(read or self.number)(v, f"{key}[{i}]") for i, v in enumerate(value)]

    def array(self, value: Any, key: str):
        """A number or a (nested) list of numbers, in the shape written: a model parameter or an
        objective option, whose shape its domain checks."""
        if isinstance(value, list):
            return [self.array(v, f"{key}[{i}]") for i, v in enumerate(value)]
        return self.number(value, key)

    def whole(self, value: Any, key: str) -> int | float:
        """A TOML integer (or float: whether it is whole, and large enough, the domain checks)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"expected a whole number, got {_describe(value)}")
        return value

    def integer(self, value: Any, key: str, minimum: int) -> int:
        k = self.whole(value, key)
        if isinstance(k, float) and not k.is_integer():
            self.fail(key, f"expected a whole number, got {_describe(value)}")
        if k < minimum:
            self.fail(key, f"must be at least {minimum}, got {int(k)}")
        return int(k)

    def flag(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            self.fail(key, f"expected true/false, got {_describe(value)}")
        return value

    def per_axis(self, value: Any, key: str, length: int, read) -> list:
        """A list, or one value for every one of `length` axes."""
        if isinstance(value, list):
            return [read(v, f"{key}[{i}]") for i, v in enumerate(value)]
        return [read(value, key)] * length

    @staticmethod
    def scalars(section: dict, key: str, names) -> set[str]:
        """The keys of `section` written as one value for every axis."""
        return {f"{key}.{k}" for k in names if k in section and not isinstance(section[k], list)}

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            self.fail(key, f"expected a string, got {_describe(value)}")
        return value

    # ---- sections --------------------------------------------------------------------------

    def problem(self, data: dict, horizon_override: int | None) -> Problem:
        self.table(data, "", TOP_KEYS)
        for key in ("dynamics", "states", "inputs", "objective"):
            if key not in data:
                self.fail(key, f"missing; add a [{key}] table (see docs/scenes.md)")
        name = self.string(data.get("name", self.path.stem), "name")
        description = self.string(data.get("description", ""), "description")
        convergence = None
        if horizon_override == "converge":  # the fixed point, with the file's [convergence] if it has one
            convergence = self.convergence(data.get("convergence", {}))
            horizon = convergence.max_steps
        elif isinstance(horizon_override, str):
            self.fail("horizon (override)", f'expected a whole number of steps or "converge", got {horizon_override!r}')
        elif horizon_override is not None:
            horizon = horizon_override
        elif "horizon" not in data:
            self.fail("horizon", 'missing; expected a whole number of time steps, e.g. horizon = 50, or "converge"')
        elif data["horizon"] == "converge":
            convergence = self.convergence(data.get("convergence", {}))
            horizon = convergence.max_steps
        else:
            horizon = self.whole(data["horizon"], "horizon")
        if "convergence" in data and convergence is None and horizon_override is None:
            self.fail("convergence", 'only with horizon = "converge"')

        model, spec = self.model(data["dynamics"])
        grid = self.states(data["states"])
        n = grid.ndim
        dynamics = self.dynamics(data["dynamics"], model, spec, n)
        inputs, inputs_key = self.inputs(data["inputs"], dynamics)
        objective = self.objective(data["objective"])
        target = self.region(data.get("target", {}), "target", n, ("boxes", "spheres", "polygons", "meshes"))
        obstacles = self.region(data.get("obstacles", {}), "obstacles", n,
                                ("boxes", "spheres", "random_spheres", "polygons", "meshes"))
        keep_in = self.region(data.get("constraints", {}), "constraints", n, ("spheres", "boxes", "polygons", "meshes"))
        starts = self.rollouts(data.get("rollouts", []))
        disturbance = self.disturbance(data["disturbance"]) if "disturbance" in data else None
        rename = {"inputs": inputs_key}
        if horizon_override is not None and convergence is None:
            rename["horizon"] = "horizon (override)"
        with self.checked(rename=rename):
            return Problem(grid=grid, inputs=inputs, dynamics=dynamics, objective=objective, horizon=horizon,
                           obstacles=obstacles, target=target, keep_in=keep_in, starts=starts,
                           name=name, description=description, convergence=convergence, disturbance=disturbance)

    def convergence(self, section: Any) -> Convergence:
        """`[convergence]`: tolerance (‖ΔV‖∞ at which V has converged; min_time: exact) and max_steps."""
        self.table(section, "convergence", ("tolerance", "max_steps"))
        tol = self.number(section.get("tolerance", Convergence.tol), "convergence.tolerance")
        steps = self.integer(section.get("max_steps", Convergence.max_steps), "convergence.max_steps", 1)
        with self.checked():
            return Convergence(tol, steps)

    def model(self, section: Any) -> tuple[str, _dynamics.BuiltinModel]:
        if not isinstance(section, dict):
            self.fail("dynamics", f"expected a table ([dynamics]), got {_describe(section)}")
        if "model" not in section:
            self.fail("dynamics.model", f"missing; expected one of {', '.join(_dynamics.MODELS)}")
        name = self.string(section["model"], "dynamics.model")
        with self.checked():
            return name, _dynamics.builtin_model(name)

    def states(self, section: Any) -> Grid:
        s = self.table(section, "states", ("lower", "upper", "points", "periodic", "clamp"),
                       ("lower", "upper", "points"))
        lower = self.numbers(s["lower"], "states.lower")
        upper = self.numbers(s["upper"], "states.upper")
        n = len(lower)
        points = self.per_axis(s["points"], "states.points", n, self.whole)
        periodic = self.per_axis(s.get("periodic", False), "states.periodic", n, self.flag)
        clamp = self.per_axis(s.get("clamp", False), "states.clamp", n, self.flag)
        with self.checked(scalars=self.scalars(s, "states", ("points",))):
            return Grid(tuple(lower), tuple(upper), tuple(points), tuple(periodic), tuple(clamp))

    def dynamics(self, section: dict, model: str, spec: _dynamics.BuiltinModel, n: int) -> _dynamics.Dynamics:
        self.table(section, "dynamics", ("model",) + spec.params)
        params = {k: (self.string(section[k], f"dynamics.{k}") if k in _TEXT_PARAMS else
                      self.array(section[k], f"dynamics.{k}")) for k in spec.params if k in section}
        with self.checked():
            return _dynamics.builtin(model, n, **params)

    def inputs(self, section: Any, dynamics: _dynamics.Dynamics) -> tuple[Any, str]:
        """The inputs (a grid, or the rows Problem checks) and the key Problem's errors name."""
        s = self.table(section, "inputs", ("lower", "upper", "points", "values"))
        if "values" in s:
            for k in ("lower", "upper", "points"):
                if k in s:
                    self.fail(f"inputs.{k}", "give either values or lower/upper/points, not both")
            rows = s["values"]
            if not isinstance(rows, list):
                self.fail("inputs.values", f"expected a list of inputs, got {_describe(rows)}")
            if all(not isinstance(r, list) for r in rows):  # one number per input: one input axis
                return self.numbers(rows, "inputs.values"), "inputs.values"
            return [self.numbers(r, f"inputs.values[{i}]") for i, r in enumerate(rows)], "inputs.values"
        for k in ("lower", "upper", "points"):
            if k not in s:
                self.fail(f"inputs.{k}", "missing; give lower, upper and points (a grid) or values (a list)")
        lower = self.per_axis(s["lower"], "inputs.lower", 1, self.number)
        upper = self.per_axis(s["upper"], "inputs.upper", 1, self.number)
        points = self.per_axis(s["points"], "inputs.points", dynamics.input_dim, self.whole)
        with self.checked(scalars=self.scalars(s, "inputs", ("lower", "upper", "points"))):
            for key, values in (("inputs.lower", lower), ("inputs.upper", upper), ("inputs.points", points)):
                dynamics.check_input_dim(len(values), key)
            return input_grid(lower, upper, points), "inputs.lower"

    def disturbance(self, section: Any) -> Disturbance:
        """`[disturbance]`: the set D as `values` (a list) or a grid (`lower`, `upper`, `points`),
        `mode` ("worst" or "expected") and, expected only, `probabilities`."""
        s = self.table(section, "disturbance", ("values", "lower", "upper", "points", "mode", "probabilities"))
        mode = self.string(s.get("mode", "worst"), "disturbance.mode")
        if "values" in s:
            for k in ("lower", "upper", "points"):
                if k in s:
                    self.fail(f"disturbance.{k}", "give either values or lower/upper/points, not both")
            rows = s["values"]
            if not isinstance(rows, list) or not rows:
                self.fail("disturbance.values", f"expected a non-empty list of disturbances, got {_describe(rows)}")
            if all(not isinstance(r, list) for r in rows):
                values = self.numbers(rows, "disturbance.values")
            else:
                values = [self.numbers(r, f"disturbance.values[{i}]") for i, r in enumerate(rows)]
        else:
            for k in ("lower", "upper", "points"):
                if k not in s:
                    self.fail(f"disturbance.{k}", "missing; give lower, upper and points (a grid) or values (a list)")
            lower = self.per_axis(s["lower"], "disturbance.lower", 1, self.number)
            upper = self.per_axis(s["upper"], "disturbance.upper", 1, self.number)
            points = self.per_axis(s["points"], "disturbance.points", len(lower), self.whole)
            with self.checked(scalars=self.scalars(s, "disturbance", ("lower", "upper", "points"))):
                values = disturbance_grid(lower, upper, points)
        p = self.numbers(s["probabilities"], "disturbance.probabilities") if "probabilities" in s else None
        with self.checked():
            return Disturbance(values, mode, p)

    def objective(self, section: Any) -> _objectives.Objective:
        if not isinstance(section, dict):
            self.fail("objective", f"expected a table ([objective]), got {_describe(section)}")
        if "kind" not in section:
            self.fail("objective.kind", f"missing; expected one of {', '.join(_objectives.KINDS)}")
        kind = self.string(section["kind"], "objective.kind")
        with self.checked():
            takes = _objectives.kind_options(kind)
        self.table(section, "objective", ("kind",) + takes)
        options = {k: self.array(section[k], f"objective.{k}") for k in takes if k in section}
        with self.checked():
            return _objectives.Objective(kind, options)

    def region(self, section: Any, key: str, n: int, kinds) -> Region:
        s = self.table(section, key, kinds)
        spheres: list[Sphere] = []
        boxes: list[Box] = []
        for i, item in enumerate(self.table_list(s.get("spheres", []), f"{key}.spheres")):
            spheres.append(self.sphere(item, f"{key}.spheres[{i}]"))
        for i, item in enumerate(self.table_list(s.get("random_spheres", []), f"{key}.random_spheres")):
            spheres.extend(self.random_spheres(item, f"{key}.random_spheres[{i}]", n))
        for i, item in enumerate(self.table_list(s.get("boxes", []), f"{key}.boxes")):
            boxes.append(self.box(item, f"{key}.boxes[{i}]"))
        polygons = [self.polygon(item, f"{key}.polygons[{i}]", n)
                    for i, item in enumerate(self.table_list(s.get("polygons", []), f"{key}.polygons"))]
        meshes = [self.mesh(item, f"{key}.meshes[{i}]", n)
                  for i, item in enumerate(self.table_list(s.get("meshes", []), f"{key}.meshes"))]
        return Region(spheres=tuple(spheres), boxes=tuple(boxes), polygons=tuple(polygons), meshes=tuple(meshes))

    def mesh(self, item: dict, key: str, n: int):
        """`path` (relative to the scene file), `scale`, `translate`, `rotate` (degrees about x, y,
        z), `axes` (the three state axes of the mesh's x, y, z, default [0, 1, 2]), `velocity`."""
        from .mesh_files import load_mesh

        self.table(item, key, ("path", "scale", "translate", "rotate", "axes", "velocity"), ("path",))
        where = self.path.parent / self.string(item["path"], f"{key}.path")
        scale = self.number(item.get("scale", 1.0), f"{key}.scale")
        translate = self.numbers(item.get("translate", [0.0, 0.0, 0.0]), f"{key}.translate")
        rotate = self.numbers(item.get("rotate", [0.0, 0.0, 0.0]), f"{key}.rotate")
        axes = self.shape_axes(item, key, n, [0, 1, 2])
        velocity = self.velocity(item, key)
        with self.checked(prefix=f"{key}."):
            return load_mesh(where, scale, translate, rotate, axes, velocity)

    def polygon(self, item: dict, key: str, n: int) -> Polygon:
        """`points` (the outer ring, [x, y] pairs), `holes` (rings), `axes` (the two state axes
        the polygon lies in, default [0, 1]) and `velocity` (2 numbers); or, instead of the rings,
        `mesh` (a file) cut at z = `height`, placed by `scale`, `rotate`, `translate`."""
        if isinstance(item, dict) and "mesh" in item:
            return self.mesh_section(item, key, n)
        self.table(item, key, ("points", "holes", "axes", "velocity", "mesh"), ("points",))
        rings = [("points", item["points"])] + [(f"holes[{j}]", h) for j, h in enumerate(self.list_of(item.get(
            "holes", []), f"{key}.holes"))]
        read = {}
        for name, ring in rings:
            ring_key = f"{key}.{name}"
            pairs = self.list_of(ring, ring_key)
            read[name] = [self.numbers(p, f"{ring_key}[{j}]") for j, p in enumerate(pairs)]
        axes = self.shape_axes(item, key, n, [0, 1])
        velocity = self.velocity(item, key)
        with self.checked(prefix=f"{key}."):
            return Polygon(read["points"], tuple(read[name] for name, _ in rings[1:]), tuple(axes), velocity)

    def mesh_section(self, item: dict, key: str, n: int) -> Polygon:
        from .mesh_files import mesh_section

        self.table(item, key, ("mesh", "height", "scale", "translate", "rotate", "axes", "velocity"), ("mesh",))
        where = self.path.parent / self.string(item["mesh"], f"{key}.mesh")
        axes = self.shape_axes(item, key, n, [0, 1])
        numbers = (self.number(item.get("height", 0.0), f"{key}.height"), self.number(item.get("scale", 1.0),
                                                                                      f"{key}.scale"),
                   self.numbers(item.get("translate", [0.0, 0.0, 0.0]), f"{key}.translate"),
                   self.numbers(item.get("rotate", [0.0, 0.0, 0.0]), f"{key}.rotate"))
        velocity = self.velocity(item, key)
        try:
            return mesh_section(where, *numbers, tuple(axes), velocity)
        except ProblemError as exc:  # the loader's "path" is this table's "mesh"
            raise SceneError(self.path, f"{key}.{'mesh' if exc.key == 'path' else exc.key}", exc.reason) from None

    def shape_axes(self, item: dict, key: str, n: int, default: list) -> list[int]:
        """A polygon's or mesh's `axes`: state axes that exist (their count the shape checks)."""
        axes = [self.integer(a, f"{key}.axes[{j}]", 0)
                for j, a in enumerate(self.list_of(item.get("axes", default), f"{key}.axes"))]
        if any(a >= n for a in axes):
            self.fail(f"{key}.axes", f"names axis {max(axes)} but the state has {n} axes (0..{n - 1})")
        return axes

    def list_of(self, value: Any, key: str) -> list:
        if not isinstance(value, list):
            self.fail(key, f"expected a list, got {_describe(value)}")
        return value

    def velocity(self, item: dict, key: str) -> tuple[float, ...] | None:
        return tuple(self.numbers(item["velocity"], f"{key}.velocity")) if "velocity" in item else None

    def sphere(self, item: dict, key: str) -> Sphere:
        self.table(item, key, ("center", "radius", "velocity"), ("center", "radius"))
        center = self.numbers(item["center"], f"{key}.center")
        radius = self.number(item["radius"], f"{key}.radius")
        velocity = self.velocity(item, key)
        with self.checked(prefix=f"{key}."):
            return Sphere(tuple(center), radius, velocity)

    def box(self, item: dict, key: str) -> Box:
        self.table(item, key, ("lower", "upper", "velocity"), ("lower", "upper"))
        lower = self.numbers(item["lower"], f"{key}.lower")
        upper = self.numbers(item["upper"], f"{key}.upper")
        velocity = self.velocity(item, key)
        with self.checked(prefix=f"{key}."):
            return Box(tuple(lower), tuple(upper), velocity)

    def random_spheres(self, item: dict, key: str, n: int) -> list[Sphere]:
        """`count` spheres drawn with numpy's default_rng(seed): centres uniform in [lower, upper]
        (one row per sphere), then radii uniform in [radius[0], radius[1]], then (if given) each
        velocity coordinate uniform in [velocity[0], velocity[1]]. The draw happens here, so the
        ranges it needs are checked here too."""
        self.table(item, key, ("count", "seed", "radius", "lower", "upper", "velocity"),
                   ("count", "seed", "radius", "lower", "upper"))
        count = self.integer(item["count"], f"{key}.count", 0)
        if count > MAX_RANDOM_SPHERES:
            self.fail(f"{key}.count", f"must be at most {MAX_RANDOM_SPHERES:,}, got {count:,}")
        seed = self.integer(item["seed"], f"{key}.seed", 0)
        radius = self.range(item["radius"], f"{key}.radius")
        if radius[0] < 0:
            self.fail(f"{key}.radius", f"radii must be non-negative, got minimum {_fmt(radius[0])}")
        lower = self.numbers(item["lower"], f"{key}.lower", self.finite)
        if len(lower) > n:
            self.fail(f"{key}.lower", f"has {_many(len(lower), 'coordinate', 'coordinates')} but the state has "
                                      f"{n} axes")
        upper = self.numbers(item["upper"], f"{key}.upper", self.finite)
        if len(upper) != len(lower):
            self.fail(f"{key}.upper", f"has {_many(len(upper), 'entry', 'entries')} but lower has {len(lower)}")
        for k, (lo, hi) in enumerate(zip(lower, upper)):
            if lo > hi:
                self.fail(f"{key}.upper", f"axis {k}: lower {_fmt(lo)} must be at most upper {_fmt(hi)}")
        velocity = self.range(item["velocity"], f"{key}.velocity") if "velocity" in item else None
        rng = np.random.default_rng(seed)
        k = len(lower)
        centers = rng.uniform(lower, upper, size=(count, k))
        radii = rng.uniform(radius[0], radius[1], size=count)
        velocities = rng.uniform(velocity[0], velocity[1], size=(count, k)) if velocity is not None else None
        with self.checked(prefix=f"{key}."):
            return [
                Sphere(tuple(centers[j]), float(radii[j]), None if velocities is None else tuple(velocities[j]))
                for j in range(count)
            ]

    def range(self, value: Any, key: str) -> list[float]:
        """[min, max] (one number: both), finite, with min <= max."""
        pair = self.per_axis(value, key, 2, self.finite)
        if len(pair) != 2:
            self.fail(key, f"has {_many(len(pair), 'entry', 'entries')}; expected 2 numbers [min, max]")
        if pair[0] > pair[1]:
            self.fail(key, f"expected [min, max] with min <= max, got [{_fmt(pair[0])}, {_fmt(pair[1])}]")
        return pair

    def rollouts(self, value: Any) -> tuple[tuple[float, ...], ...]:
        starts = []
        for i, item in enumerate(self.table_list(value, "rollouts")):
            key = f"rollouts[{i}]"
            self.table(item, key, ("start",), ("start",))
            starts.append(tuple(self.numbers(item["start"], f"{key}.start")))
        return tuple(starts)


def _many(k: int, one: str, many: str) -> str:
    return f"{k} {one if k == 1 else many}"


def _fmt(x: float) -> str:
    return f"{x:g}"
