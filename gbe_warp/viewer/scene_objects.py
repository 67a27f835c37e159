"""The scene itself: state bounds as a wireframe, obstacles (red), the target (translucent
green), keep-in sets (translucent blue), moving shapes animated at center + t·velocity.

Everything is drawn in state coordinates under `/meshcat`, whose transform fits the bounds
into the default camera's view. In plane mode (1-D/2-D grids, Dubins) circles are flat discs
in the (x1, x2) plane; in space mode a shape that tests fewer than three axes is extruded over
the untested ones (a circle becomes a cylinder through the bounds)."""

from __future__ import annotations

import numpy as np

from ._data import ViewData

OBSTACLE = 0xD62728
TARGET = 0x2CA02C
KEEP_IN = 0x1F77B4
BOUNDS = 0x333333
FLOOR = 0xE4E4E8
TRAJECTORY_COLORS = (0x1F5FBF, 0xFF7F0E, 0x9467BD, 0x8C564B, 0xE377C2, 0x17BECF, 0x7F7F7F, 0xBCBD22)


def extent(data: ViewData) -> float:
    """The largest side of the displayed bounds: sizes of markers are fractions of it."""
    return float(max(data.upper[a] - data.lower[a] for a in data.display_axes))


def plane_thickness(data: ViewData) -> float:
    return 0.012 * extent(data)


def view_bounds(data: ViewData) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners of the view box (plane mode: a thin slab at z = 0)."""
    lo, hi = np.zeros(3), np.zeros(3)
    for k, a in enumerate(data.display_axes):
        lo[k], hi[k] = data.lower[a], data.upper[a]
    if len(data.display_axes) == 1:
        lo[1], hi[1] = -0.02 * extent(data), 0.02 * extent(data)
    return lo, hi


def to_view(data: ViewData, states: np.ndarray, z: float = 0.0) -> np.ndarray:
    """State rows (..., n) to view points (..., 3): the display axes, then `z` in plane mode."""
    states = np.asarray(states, dtype=np.float64)
    out = np.full(states.shape[:-1] + (3,), float(z))
    for k, a in enumerate(data.display_axes):
        out[..., k] = states[..., a]
    return out


def root_transform(data: ViewData) -> np.ndarray:
    """Fit the bounds into [-1, 1] round the origin, where meshcat's camera looks. One scale for
    all axes unless their sides differ more than 5-fold (then each axis fills [-1, 1])."""
    lo, hi = view_bounds(data)
    side = hi - lo
    shown = side[: len(data.display_axes)]
    if shown.max() / max(shown.min(), 1e-300) > 5 and data.mode == "space":
        scale = np.where(side > 0, 2.0 / np.maximum(side, 1e-300), 2.0 / shown.max())
    else:
        scale = np.full(3, 2.0 / shown.max())
    m = np.diag([*scale, 1.0])
    m[:3, 3] = -scale * (lo + hi) / 2
    return m


def translation(p) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


def rotation_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


_X_TO_Z = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)  # three.js cylinders run along y


def _material(g, color, opacity=1.0, **kwargs):
    return g.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1, depthWrite=opacity >= 1, **kwargs)


class ViewFrame:
    """What a shape needs to draw itself (`Shape.view_geometry`): meshcat's geometry module `g`,
    the view bounds, the plane thickness, and state → view conversions."""

    upright = _X_TO_Z

    def __init__(self, data: ViewData):
        import meshcat.geometry as g

        self.g = g
        self.mode = data.mode
        self.ndim = data.ndim
        self.shown = len(data.display_axes)
        self.lower, self.upper = view_bounds(data)
        self.thickness = plane_thickness(data)
        self.extent = extent(data)
        self._data = data

    def to_view(self, states, z: float = 0.0) -> np.ndarray:
        return to_view(self._data, states, z)

    @staticmethod
    def translation(p) -> np.ndarray:
        return translation(p)


def _padded(values, n: int) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    return np.pad(values, (0, n - values.size))


def _circle(radius: float, z: float, segments: int = 96):
    """A circle round the origin in the view's (x, y) plane at height z, as a line loop."""
    import meshcat.geometry as g

    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    points = np.stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, z)]).astype(np.float32)
    return g.LineLoop(g.PointsGeometry(points), g.LineBasicMaterial(color=KEEP_IN))


def draw_bounds(vis, data: ViewData) -> None:
    """The state bounds of the displayed axes as twelve edges (four in plane mode)."""
    import meshcat.geometry as g

    lo, hi = view_bounds(data)
    if data.mode == "plane":
        corners = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]])
        edges = [(0, 1), (1, 2), (2, 3), (3, 0)]
    else:
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        edges = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
    points = np.array([[corners[i], corners[j]] for i, j in edges]).reshape(-1, 3).T.astype(np.float32)
    vis["bounds"].set_object(g.LineSegments(g.PointsGeometry(points), g.LineBasicMaterial(color=BOUNDS)))
    if data.mode == "plane":  # a floor, so that the level-set regions stand out against it
        floor = corners.copy()
        floor[:, 2] = -plane_thickness(data)
        vis["bounds/floor"].set_object(g.TriangularMeshGeometry(floor, [[0, 1, 2], [0, 2, 3]]),
                                       g.MeshBasicMaterial(color=FLOOR))


def draw_shapes(vis, data: ViewData, animation, frames_per_step: float, clip_steps: int) -> dict:
    """Obstacles, target and keep-in sets, moving ones animated over steps 0..clip_steps;
    returns how many of each were drawn."""
    import meshcat.geometry as g

    view = ViewFrame(data)
    counts = {}
    groups = (
        ("obstacles", data.obstacles, dict(color=OBSTACLE)),
        ("target", data.target, dict(color=TARGET, opacity=0.6)),
        ("keep_in", data.keep_in, dict(color=KEEP_IN, opacity=0.18)),
    )
    for group, shapes, style in groups:
        for i, shape in enumerate(shapes):
            geometry, transform = shape.view_geometry(view)
            node = vis[f"{group}/{shape.kind}_{i}"]
            if group == "keep_in" and data.mode == "plane" and shape.kind == "sphere" and shape.ndim >= 2:
                # A keep-in disc would hide the sets inside it: draw its rim instead.
                transform = translation(to_view(data, _padded(shape.center, data.ndim)))
                node.set_object(_circle(shape.radius, 1.2 * plane_thickness(data)))
            else:
                node.set_object(geometry, _material(g, **style))
            node.set_transform(transform)
            if shape.moving and clip_steps > 0:
                shift = to_view(data, shape.state_velocity(data.ndim))
                if data.mode == "plane":
                    shift[2] = 0.0
                for t in (0, clip_steps):
                    with animation.at_frame(vis, t * frames_per_step) as frame:
                        frame[f"{group}/{shape.kind}_{i}"].set_transform(translation(t * shift) @ transform)
        counts[group] = len(shapes)
    return counts
