"""Level sets of V(·, 0): the invariant set {V < 0} of a "max" problem, the reach-within-k-steps
sets {V ≤ k} of "min_time", sublevel sets otherwise — closed surfaces on 3-D grids, filled
regions with outlines on 2-D grids (and on heading slices of a Dubins grid).

V is taken as the piecewise-linear interpolant of the node values on a Kuhn (simplex) split of
the grid cells: marching tetrahedra in 3-D, marching triangles in 2-D, vectorised in NumPy.
(trimesh's `matrix_to_marching_cubes` needs scikit-image and only contours a boolean occupancy
matrix, so it would place every surface half-way between nodes; interpolating V puts it where
V crosses the level.) trimesh then merges and cleans the mesh. Infeasible nodes (+inf, NaN)
count as outside every set."""

from __future__ import annotations

from dataclasses import dataclass
from itertools import permutations

import numpy as np

from ..errors import GbeError
from ._data import ViewData


@dataclass(frozen=True)
class LevelSet:
    """One set {V ≤ level} (or {V < level} when `strict`), labelled for the viewer's tree."""

    level: float
    strict: bool
    label: str


@dataclass(frozen=True)
class Slice:
    """Node indices fixing the slice axes, the coordinates they stand for, and a tree label."""

    indices: tuple[int, ...]
    values: tuple[float, ...]
    label: str


def default_levels(data: ViewData, levels=None) -> list[LevelSet]:
    """The sets worth looking at for the result's objective; `levels` overrides the numbers."""
    finite = data.value[np.isfinite(data.value)]
    if data.objective == "max":
        values = [0.0] if levels is None else list(levels)
        return [LevelSet(float(v), True, f"V<{_num(v)}") for v in values]
    if data.objective == "min_time":
        if levels is None:
            # Spread over the steps the reached nodes (V < T) need: quartiles, then nearly all.
            T = max(int(data.horizon), 1)
            reached = finite[finite < T - 1e-3]
            ks = np.ceil(np.quantile(reached, [0.25, 0.5, 0.75, 0.98]) - 1e-6) if reached.size else []
            levels = sorted({int(min(k, T - 1)) for k in ks if k >= 1})
        return [LevelSet(float(k), False, f"V<={_num(k)}") for k in levels]
    if levels is None:
        if finite.size == 0:
            return []
        levels = sorted(set(np.quantile(finite, [0.25, 0.5, 0.75]).round(6).tolist()))
    return [LevelSet(float(v), False, f"V<={_num(v)}") for v in levels]


def _num(v: float) -> str:
    return f"{v:g}" if float(v) == int(v) else f"{v:.3g}"


def slices(data: ViewData, requested=None) -> list[Slice]:
    """Slices through the slice axes: the requested coordinates (snapped to the nearest node),
    else 8 headings round the circle for Dubins, else the middle node of each slice axis."""
    axes = data.slice_axes
    if not axes:
        return [Slice((), (), "")]
    if requested:
        picked = []
        for values in requested:
            values = tuple(float(v) for v in np.atleast_1d(values))
            if len(values) != len(axes):
                raise GbeError(f"--slice needs {len(axes)} comma-separated value(s) (state axes "
                               f"{', '.join(str(a + 1) for a in axes)}), got {len(values)}")
            picked.append(tuple(_nearest_node(data, a, v) for a, v in zip(axes, values)))
    elif data.heading_axis is not None:
        count = int(data.points[data.heading_axis])
        picked = [(j,) for j in sorted({int(round(i * count / 8)) % count for i in range(8)})]
    else:
        picked = [tuple(int(data.points[a]) // 2 for a in axes)]
    out = []
    for idx in dict.fromkeys(picked):
        coords = tuple(float(data.axis_nodes(a)[j]) for a, j in zip(axes, idx))
        if data.heading_axis is not None:
            label = f"heading={coords[0]:.2f}"
        else:
            label = ",".join(f"x{a + 1}={c:.3g}" for a, c in zip(axes, coords))
        out.append(Slice(idx, coords, label))
    return out


def _nearest_node(data: ViewData, axis: int, value: float) -> int:
    nodes = data.axis_nodes(axis)
    if data.periodic[axis]:
        period = data.upper[axis] - data.lower[axis]
        d = np.abs((value - nodes + period / 2) % period - period / 2)
    else:
        if not data.lower[axis] <= value <= data.upper[axis]:
            raise GbeError(f"--slice {value:g} is outside state axis {axis + 1}'s bounds "
                           f"[{data.lower[axis]:g}, {data.upper[axis]:g}]")
        d = np.abs(nodes - value)
    return int(np.argmin(d))


def sliced_value(data: ViewData, cut: Slice) -> np.ndarray:
    """V(·, 0) on the display axes, the slice axes fixed at the slice's nodes."""
    index = [slice(None)] * data.ndim
    for a, j in zip(data.slice_axes, cut.indices):
        index[a] = j
    return data.value[tuple(index)]


def _signed(value: np.ndarray, level: LevelSet) -> np.ndarray:
    """f = V − level with infeasible nodes made plainly positive (outside): f < 0 (or ≤ 0) inside."""
    f = np.asarray(value, dtype=np.float64) - level.level
    finite = np.isfinite(f)
    big = max(float(np.max(np.abs(f[finite]))) if finite.any() else 1.0, 1e-9)
    f = np.where(finite, f, big)
    if not level.strict:
        # {f ≤ 0} as {f − ε < 0}: one strict rule for both, ε far below any value spacing.
        f = f - 1e-7 * big
    return f


def _axis_coords(data: ViewData, axes, field: np.ndarray):
    """Node coordinates per display axis; periodic axes get their first node again at `upper`."""
    coords = []
    for k, a in enumerate(axes):
        c = data.axis_nodes(a)
        if data.periodic[a]:
            c = np.append(c, data.upper[a])
            field = np.concatenate([field, np.take(field, [0], axis=k)], axis=k)
        coords.append(c)
    return coords, field


def _edge_points(p, f, i, j):
    """Where f crosses 0 on the edges (i, j) of each simplex: p (N, V, d), f (N, V), i/j (N,)."""
    rows = np.arange(p.shape[0])
    fi, fj = f[rows, i], f[rows, j]
    t = fi / (fi - fj)
    return p[rows, i] + t[:, None] * (p[rows, j] - p[rows, i])


def _simplices(field: np.ndarray, coords, inside_any: np.ndarray):
    """Vertex positions (N, d+1, d) and values (N, d+1) of the Kuhn simplices of the cells that
    straddle the level; `inside_any` flags nodes with f < 0."""
    d = field.ndim
    shape = np.array(field.shape) - 1
    corner_offsets = np.array(np.meshgrid(*[[0, 1]] * d, indexing="ij")).reshape(d, -1).T  # (2^d, d)
    corner_vals = np.stack([field[tuple(slice(o, o + s) for o, s in zip(off, shape))] for off in corner_offsets], -1)
    corner_in = corner_vals < 0
    active = corner_in.any(-1) & ~corner_in.all(-1)
    cells = np.argwhere(active)  # (C, d)
    vals = corner_vals[active]  # (C, 2^d)
    weights = 2 ** np.arange(d - 1, -1, -1)
    simplices = []
    for perm in permutations(range(d)):
        path = [0]
        for axis in perm:
            path.append(path[-1] + int(weights[axis]))
        simplices.append(path)
    simplices = np.array(simplices)  # (d!, d+1) corner ids: 0 → … → 2^d−1 along the cube diagonal
    node = cells[:, None, None, :] + corner_offsets[simplices][None]  # (C, d!, d+1, d)
    pos = np.stack([coords[k][node[..., k]] for k in range(d)], -1).reshape(-1, d + 1, d)
    f = vals[:, simplices].reshape(-1, d + 1)
    return pos, f


def surface(field: np.ndarray, coords):
    """The closed boundary of {f < 0} on a 3-D grid (marching tetrahedra), capped where the set
    meets the grid's edge: vertices (V, 3), faces (F, 3), facing out of the set.

    Works in index space (where every cell is a unit cube, so orientation is well defined even
    for the zero-thickness cells of the padding that makes the caps), then maps to `coords`."""
    big = max(float(np.max(np.abs(field))), 1e-9)
    field = np.pad(field, 1, constant_values=big)
    coords = [np.concatenate([[c[0]], c, [c[-1]]]) for c in coords]  # zero-thickness pad: caps at the bounds
    index = [np.arange(len(c), dtype=np.float64) for c in coords]
    pos, f = _simplices(field, index, field < 0)
    inside = f < 0
    count = inside.sum(1)
    tris, outward = [], []
    for lone_inside, sel in ((True, count == 1), (False, count == 3)):
        if not sel.any():
            continue
        p, v, b = pos[sel], f[sel], inside[sel]
        order = np.argsort(~b if lone_inside else b, axis=1, kind="stable")  # the lone vertex first
        a = order[:, 0]
        tris.append(np.stack([_edge_points(p, v, a, order[:, k]) for k in (1, 2, 3)], 1))
        outward.append(_outward(p, b))
    sel = count == 2
    if sel.any():
        p, v, b = pos[sel], f[sel], inside[sel]
        order = np.argsort(~b, axis=1, kind="stable")
        i0, i1, o0, o1 = (order[:, k] for k in range(4))
        q = [_edge_points(p, v, i0, o0), _edge_points(p, v, i0, o1), _edge_points(p, v, i1, o1), _edge_points(p, v, i1, o0)]
        tris += [np.stack([q[0], q[1], q[2]], 1), np.stack([q[0], q[2], q[3]], 1)]
        outward += [_outward(p, b)] * 2
    if not tris:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    tri = np.concatenate(tris)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, np.concatenate(outward)) < 0
    tri[flip] = tri[flip][:, ::-1]
    vertices = tri.reshape(-1, 3)
    vertices = np.stack([np.interp(vertices[:, k], index[k], coords[k]) for k in range(3)], -1)
    import trimesh

    mesh = trimesh.Trimesh(vertices=vertices, faces=np.arange(len(vertices)).reshape(-1, 3), process=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _outward(pos, inside):
    """Out of the set, per tetrahedron: mean of its outside corners minus mean of its inside ones."""
    w_in = inside / inside.sum(1, keepdims=True)
    w_out = ~inside / (~inside).sum(1, keepdims=True)
    return np.einsum("nv,nvd->nd", w_out, pos) - np.einsum("nv,nvd->nd", w_in, pos)


def filled(field: np.ndarray, coords):
    """{f < 0} on a 2-D grid as triangles (marching triangles) plus its outline as segments:
    vertices (V, 2), faces (F, 3), segments (S, 2, 2)."""
    pos, f = _simplices(field, coords, field < 0)
    # _simplices keeps only straddling cells; the cells wholly inside are added as two triangles.
    inside = f < 0
    count = inside.sum(1)
    tris, segs = [], []
    sel = count == 1
    if sel.any():
        p, v, b = pos[sel], f[sel], inside[sel]
        order = np.argsort(~b, axis=1, kind="stable")
        e1, e2 = _edge_points(p, v, order[:, 0], order[:, 1]), _edge_points(p, v, order[:, 0], order[:, 2])
        tris.append(np.stack([p[np.arange(len(p)), order[:, 0]], e1, e2], 1))
        segs.append(np.stack([e1, e2], 1))
    sel = count == 2
    if sel.any():
        p, v, b = pos[sel], f[sel], inside[sel]
        order = np.argsort(~b, axis=1, kind="stable")
        rows = np.arange(len(p))
        a, c, o = p[rows, order[:, 0]], p[rows, order[:, 1]], order[:, 2]
        ea, ec = _edge_points(p, v, order[:, 0], o), _edge_points(p, v, order[:, 1], o)
        tris.append(np.stack([a, c, ec], 1))
        tris.append(np.stack([a, ec, ea], 1))
        segs.append(np.stack([ea, ec], 1))
    sel = count == 3
    if sel.any():
        tris.append(pos[sel])
    full = _full_cells(field, coords)
    if full is not None:
        tris.append(full)
    if not tris:
        return np.zeros((0, 2)), np.zeros((0, 3), dtype=np.int64), np.zeros((0, 2, 2))
    tri = np.concatenate(tris)
    seg = np.concatenate(segs) if segs else np.zeros((0, 2, 2))
    return tri.reshape(-1, 2), np.arange(tri.shape[0] * 3).reshape(-1, 3), seg


def _full_cells(field, coords):
    """Two triangles for every cell whose four corners are all inside."""
    inside = field < 0
    full = inside[:-1, :-1] & inside[1:, :-1] & inside[:-1, 1:] & inside[1:, 1:]
    if not full.any():
        return None
    i, j = np.nonzero(full)
    x0, x1, y0, y1 = coords[0][i], coords[0][i + 1], coords[1][j], coords[1][j + 1]
    a, b, c, d = (np.stack(q, -1) for q in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def level_set_geometry(data: ViewData, cut: Slice, level: LevelSet):
    """The set's geometry on the display axes: ("surface", V, F) in space mode,
    ("region", V, F, segments) in plane mode; None where the set is empty."""
    value = sliced_value(data, cut)
    f = _signed(value, level)
    axes = data.display_axes
    if len(axes) == 1:  # a 1-D grid: draw the set as a band of the plane
        f = np.stack([f, f], axis=1)
        coords, f = _axis_coords(data, axes, f)
        coords.append(np.array([-0.5, 0.5]) * 0.04 * (data.upper[0] - data.lower[0]))
    else:
        coords, f = _axis_coords(data, axes, f)
    if not (f < 0).any():
        return None
    if data.mode == "space":
        vertices, faces = surface(f, coords)
        return ("surface", vertices, faces) if len(faces) else None
    vertices, faces, segments = filled(f, coords)
    return ("region", vertices, faces, segments) if len(faces) else None


_PALETTE = np.array([[0.27, 0.00, 0.33], [0.23, 0.32, 0.55], [0.13, 0.57, 0.55], [0.37, 0.79, 0.38], [0.99, 0.91, 0.14]])


def level_color(i: int, count: int) -> int:
    """Viridis-like: dark for the first (smallest) set, yellow for the last."""
    x = 0.15 + 0.8 * (i / (count - 1)) if count > 1 else 0.45
    rgb = [np.interp(x, np.linspace(0, 1, len(_PALETTE)), _PALETTE[:, c]) for c in range(3)]
    return int(round(rgb[0] * 255)) << 16 | int(round(rgb[1] * 255)) << 8 | int(round(rgb[2] * 255))


def draw_level_sets(vis, data: ViewData, requested_slices=None, levels=None) -> list[str]:
    """Every level set of every slice under `value/<slice>/<set>`; only the first slice is
    visible, the others are toggled in meshcat's tree (or the HTML export's slice control).
    Returns the slice labels, in order."""
    import meshcat.geometry as g

    from .scene_objects import plane_thickness

    sets = default_levels(data, levels)
    cuts = slices(data, requested_slices)
    labels = []
    for s_index, cut in enumerate(cuts):
        name = cut.label or "all"
        labels.append(name)
        for i, level in enumerate(sets):
            geometry = level_set_geometry(data, cut, level)
            if geometry is None:
                continue
            color = level_color(i, len(sets))
            node = vis[f"value/{name}/{level.label}"]
            if geometry[0] == "surface":
                _, vertices, faces = geometry
                node.set_object(g.TriangularMeshGeometry(vertices, faces),
                                g.MeshLambertMaterial(color=color, opacity=0.22, transparent=True, depthWrite=False))
            else:
                _, vertices, faces, segments = geometry
                # Nested regions: the smaller (earlier) sets sit higher so none hides another.
                z = -plane_thickness(data) * (0.2 + 0.1 * i)
                v3 = np.column_stack([vertices, np.full(len(vertices), z)])
                node.set_object(g.TriangularMeshGeometry(v3, faces),
                                g.MeshBasicMaterial(color=color))
                if len(segments):
                    lines = np.concatenate([segments.reshape(-1, 2), np.full((segments.size // 2, 1), z * 0.9)], 1)
                    node["outline"].set_object(g.LineSegments(g.PointsGeometry(lines.T.astype(np.float32)),
                                                              g.LineBasicMaterial(color=0x222222)))
            if data.mode == "space" and i > 0:  # nested shells: show the innermost, toggle the rest
                node.set_property("visible", False)
        if s_index > 0:
            vis[f"value/{name}"].set_property("visible", False)
    return labels
