"""Draw a whole result into a meshcat `Visualizer` (live or recording): camera and background,
scene, level sets, rollouts, and one animation for everything that moves."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ProblemError
from . import level_sets, scene_objects, trajectories
from ._data import ViewData

FPS = 30
#: The most levels, slices to cut them at, and level sets (levels × slices: a mesh each; 32 × 8
#: Dubins headings make a 100-MB page) one view draws.
MAX_LEVELS = 32
MAX_SLICES = 32
MAX_SETS = 256


def import_meshcat():
    """meshcat, imported quietly (its server module imports a pyzmq name deprecated since 17)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.servers.zmqserver  # noqa: F401
        import meshcat.visualizer  # noqa: F401
    return meshcat


@dataclass(frozen=True)
class ViewOptions:
    """`slices`: coordinates of the slice axes to cut level sets at (one tuple each; None: the
    defaults of `level_sets.slices`); `levels`: the level numbers (None: by objective);
    `values`: draw level sets at all; `step_seconds`: animation time of one time step."""

    slices: tuple[tuple[float, ...], ...] | None = None
    levels: tuple[float, ...] | None = None
    values: bool = True
    step_seconds: float = 0.2

    def __post_init__(self) -> None:
        """Finite numbers, and few enough sets that the page is drawn, not the memory exhausted
        (each level of each slice is a mesh: 5,000 levels took 24 GB before this check)."""
        levels, slices = self.levels or (), self.slices or ()
        if len(levels) > MAX_LEVELS:
            raise ProblemError("levels", f"at most {MAX_LEVELS} levels, got {len(levels)}")
        if len(slices) > MAX_SLICES:
            raise ProblemError("slices", f"at most {MAX_SLICES} slices, got {len(slices)}")
        for key, group in [("levels", levels), *(("slices", s) for s in slices)]:
            if not all(np.isfinite(v) for v in group):
                raise ProblemError(key, f"must be finite numbers, got {', '.join(str(v) for v in group)}")
        if len(levels) * len(slices) > MAX_SETS:
            raise ProblemError("levels", f"{len(levels)} levels at {len(slices)} slices make "
                                         f"{len(levels) * len(slices)} level sets; at most {MAX_SETS}")
        if not self.step_seconds > 0 or not np.isfinite(self.step_seconds):
            raise ProblemError("step_seconds", f"must be a positive number of seconds, got {self.step_seconds}")


@dataclass(frozen=True)
class DrawSummary:
    counts: dict
    slice_labels: tuple[str, ...]
    animated: bool
    #: (what, colour 0xRRGGBB) for every colour drawn: the level sets, the rollouts, the regions.
    legend: tuple[tuple[str, int], ...] = ()


_STATUS = {0: "ran the horizon", 1: "reached the target", 2: "no admissible input", 3: "infeasible start"}


def legend(data: ViewData, options: ViewOptions) -> tuple[tuple[str, int], ...]:
    """What each colour of the view means, in drawing order."""
    entries = []
    if options.values:
        sets = level_sets.default_levels(data, options.levels)
        for i, level in enumerate(sets):
            what = f"{level.label.replace('<=', ' ≤ ').replace('<', ' < ')}"
            if data.objective == "min_time":
                what += f" (reached within {level.label.split('<=')[-1]} steps)"
            entries.append((what, level_sets.level_color(i, len(sets))))
    for i, rollout in enumerate(data.rollouts):
        steps = len(rollout.states) - 1
        entries.append((f"rollout {i}: {_STATUS.get(rollout.status, 'stopped')} after {steps} steps",
                        scene_objects.TRAJECTORY_COLORS[i % len(scene_objects.TRAJECTORY_COLORS)]))
    for what, shapes, color in (("obstacles", data.obstacles, scene_objects.OBSTACLE),
                                ("target", data.target, scene_objects.TARGET),
                                ("keep-in sets", data.keep_in, scene_objects.KEEP_IN)):
        if shapes:
            entries.append((what, color))
    return tuple(entries)


def _camera(vis, data: ViewData) -> None:
    if data.mode == "plane":
        eye = np.array([0.0, -1.05, 1.45])
    else:
        eye = np.array([1.75, -1.95, 1.3])
    # The camera sits in meshcat's y-up "rotated" frame: world (x, y, z) is (x, z, -y) there.
    vis["/Cameras/default/rotated/<object>"].set_property("position", [eye[0], eye[2], -eye[1]])
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", [0.98, 0.98, 0.99])  # RGB in 0..1
    vis["/Background"].set_property("bottom_color", [0.77, 0.80, 0.85])
    vis["/Grid"].set_property("visible", False)


def draw(vis, data: ViewData, options: ViewOptions = ViewOptions(), animate: bool = True,
         after_each=None) -> DrawSummary:
    """Everything, in the order a live viewer should show it: scene, value sets, then the rollouts
    one by one (`after_each(i)` after each), then the animation."""
    import meshcat.animation

    vis.set_transform(scene_objects.root_transform(data))
    _camera(vis, data)
    frames_per_step = FPS * float(options.step_seconds)
    animation = meshcat.animation.Animation(default_framerate=FPS)
    steps = trajectories.clip_steps(data)
    scene_objects.draw_bounds(vis, data)
    counts = scene_objects.draw_shapes(vis, data, animation, frames_per_step, steps)
    labels = level_sets.draw_level_sets(vis, data, options.slices, options.levels) if options.values else []
    end = trajectories.clip_steps(data)
    for i, rollout in enumerate(data.rollouts):
        trajectories.draw_rollout(vis, data, i, rollout, animation, frames_per_step, end)
        if after_each is not None:
            after_each(i)
    counts["rollouts"] = len(data.rollouts)
    animated = bool(animation.clips) and animate
    if animated:
        # Every clip lasts `steps` steps, so looping keeps agents and obstacles in step.
        vis.set_animation(animation, play=True, repetitions=10000)
    return DrawSummary(counts, tuple(labels), animated, legend(data, options))
