"""Regions: unions of shapes (gbe_warp/shapes), static or moving — obstacles, targets and
keep-in constraints. A shape with k coordinates tests only the first k state axes."""

from __future__ import annotations

from typing import Iterable

import numpy as np

from .errors import ProblemError
from .shapes import SHAPES, Box, Mesh, Polygon, Shape, Sphere

__all__ = ["Box", "Mesh", "Polygon", "Region", "Sphere", "mesh", "polygon"]


class Region:
    """A union of shapes (empty by default: contains nothing). `Region(spheres=..., boxes=...)`
    or `Region(shapes=[...])`; `region.spheres`, `region.boxes` list the shapes of each kind."""

    __slots__ = ("shapes",)

    def __init__(self, spheres: Iterable[Sphere] = (), boxes: Iterable[Box] = (), shapes: Iterable[Shape] = (),
                 polygons: Iterable[Polygon] = (), meshes: Iterable[Mesh] = ()):
        given = (*spheres, *boxes, *polygons, *meshes, *shapes)
        for shape in given:
            if not isinstance(shape, SHAPES):
                raise ProblemError("region", f"expected shapes ({', '.join(s.kind for s in SHAPES)}), got {shape!r}")
        # Grouped by kind in registry order: the order of the kernels' packed table.
        object.__setattr__(self, "shapes", tuple(s for kind in SHAPES for s in given if type(s) is kind))

    def __setattr__(self, name, value):
        raise AttributeError("Region is immutable")

    def __eq__(self, other) -> bool:
        return isinstance(other, Region) and self.shapes == other.shapes

    def __hash__(self) -> int:
        return hash(self.shapes)

    def __repr__(self) -> str:
        return f"Region({', '.join(map(repr, self.shapes))})"

    def __bool__(self) -> bool:
        return bool(self.shapes)

    def of_kind(self, kind: type[Shape]) -> tuple[Shape, ...]:
        return tuple(s for s in self.shapes if type(s) is kind)

    @property
    def spheres(self) -> tuple[Sphere, ...]:
        return self.of_kind(Sphere)  # type: ignore[return-value]

    @property
    def boxes(self) -> tuple[Box, ...]:
        return self.of_kind(Box)  # type: ignore[return-value]

    @property
    def polygons(self) -> tuple[Polygon, ...]:
        return self.of_kind(Polygon)  # type: ignore[return-value]

    @property
    def meshes(self) -> tuple[Mesh, ...]:
        return self.of_kind(Mesh)  # type: ignore[return-value]

    @property
    def moving(self) -> bool:
        return any(s.moving for s in self.shapes)

    @property
    def tested_axes(self) -> set[int]:
        """The state axes any of the shapes tests."""
        return {k for s in self.shapes for k in s.tested_axes}

    def contains(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        states = np.asarray(states, dtype=np.float64)
        inside = np.zeros(states.shape[:-1], dtype=bool)
        for shape in self.shapes:
            inside |= shape.contains(states, t)
        return inside

    def keep_in_value(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """g_t(x) = max over shapes of their level (spheres: |x − c(t)|² − r²): negative inside all."""
        states = np.asarray(states, dtype=np.float64)
        g = np.full(states.shape[:-1], -np.inf)
        for shape in self.shapes:
            g = np.maximum(g, shape.level(states, t))
        return g

    def check_dim(self, n: int, key: str) -> None:
        for kind in SHAPES:
            for i, s in enumerate(self.of_kind(kind)):
                if s.ndim > n:
                    raise ProblemError(f"{key}.{kind.plural}[{i}].{kind.position_key}",
                                       f"has {s.ndim} coordinates but the state has {n}")

    def table(self, kind: type[Shape], n: int) -> np.ndarray:
        """The shapes of one kind packed one row each (result files keep these tables)."""
        rows = [s.pack(n) for s in self.of_kind(kind)]
        width = max([kind.row_width(n)] + [r.size for r in rows])
        return np.stack([np.pad(r, (0, width - r.size)) for r in rows]) if rows else np.zeros((0, width), np.float32)

    def packed(self, n: int) -> tuple[np.ndarray, list[int]]:
        """Every shape in one float32 table (rows padded to the widest kind) and the first row of
        each kind, plus the end: the kernels' `Regions` struct."""
        packs = [[s.pack(n) for s in self.of_kind(kind)] for kind in SHAPES]
        width = max([kind.row_width(n) for kind in SHAPES] + [p.size for kind in packs for p in kind])
        rows, starts = [], [0]
        for kind in packs:
            rows.extend(np.pad(p, (0, width - p.size)) for p in kind)
            starts.append(len(rows))
        table = np.stack(rows) if rows else np.zeros((0, width), dtype=np.float32)
        return table, starts

    # Kept for readers of the old API and of result files.
    def sphere_table(self, n: int) -> np.ndarray:
        return self.table(Sphere, n)

    def box_table(self, n: int) -> np.ndarray:
        return self.table(Box, n)


def polygon(points, holes=(), axes=(0, 1), velocity=None) -> Polygon:
    """A planar polygon (rings of [x, y] points, holes allowed) over two state axes."""
    return Polygon(points, tuple(holes), tuple(axes), velocity)


def mesh(path, scale: float = 1.0, translate=(0.0, 0.0, 0.0), rotate=(0.0, 0.0, 0.0), axes=(0, 1, 2),
         velocity=None) -> Mesh:
    """A triangle mesh from a file (STL, OBJ, PLY, GLB, …), scaled, rotated (degrees about x, y,
    z) and moved, over three state axes (gbe_warp/mesh_files.py)."""
    from .mesh_files import load_mesh

    return load_mesh(path, scale, translate, rotate, axes, velocity)
