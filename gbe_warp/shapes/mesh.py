"""Triangle meshes over three state axes (a room, a warehouse, a scanned object): inside by the
mesh's generalised winding number — at least 1/2 — which is exact for closed, consistently
oriented meshes and degrades gracefully on open ones (a point nearly enclosed counts as inside;
the loader orients the faces, mesh_files.py), and strictly inside: farther than SURFACE × the
mesh's diagonal from every triangle (a point on a face, whose distance float32 computes as 1e-8
rather than 0, is outside, as it is for a box); the exact Euclidean signed distance to the
nearest triangle. The mesh moves with `velocity` per step.

The kernels query a `wp.Mesh` (a BVH) built once per device from the vertices (args.py); the row
holds what the kernel needs besides it (axes, velocity, bounding box), and the vertices and faces
travel beside the row in result files (`side_arrays`)."""


import functools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import ProblemError
from .base import MAX_COORDINATE, KernelFuncs, Shape, floats

#: axes(3) | velocity(3) | bounding box lo(3), hi(3) | faces | vertices | surface thickness.
ROW = 15
#: How far from the triangles, relative to the mesh's diagonal, a point counts as on the surface.
SURFACE = 1.0e-6
#: Points × triangles per NumPy chunk (the host-side tests are exact, not fast).
_CHUNK = 1 << 22


@dataclass(frozen=True, eq=False)
class Mesh(Shape):
    """Triangles `faces` (F, 3 vertex indices) over `vertices` (V, 3), in the state axes `axes`
    (default the first three), moving at `velocity` per step; `source` names the file it came from."""

    vertices: np.ndarray
    faces: np.ndarray
    axes: tuple[int, int, int] = (0, 1, 2)
    velocity: tuple[float, float, float] | None = None
    source: str = ""

    kind = "mesh"
    plural = "meshes"
    position_key = "vertices"
    reads_meshes: ClassVar[bool] = True

    def __post_init__(self) -> None:
        try:
            v = np.array(self.vertices, dtype=np.float64)
            f = np.array(self.faces)
        except (TypeError, ValueError):
            raise ProblemError("vertices", "expected (V, 3) vertices and (F, 3) faces") from None
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3:
            raise ProblemError("vertices", f"expected at least 3 vertices of 3 coordinates, got shape {v.shape}")
        floats(v.ravel(), "vertices")
        if np.any(np.abs(v) > MAX_COORDINATE):
            raise ProblemError("vertices", f"must lie within ±{MAX_COORDINATE:g}")
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] == 0 or f.dtype.kind not in "iu":
            raise ProblemError("faces", f"expected (F, 3) whole-number vertex indices, got shape {f.shape}")
        if f.min() < 0 or f.max() >= v.shape[0]:
            raise ProblemError("faces", f"vertex indices must be in 0..{v.shape[0] - 1}")
        f = f.astype(np.int64)
        v.setflags(write=False)
        f.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        try:
            axes = tuple(int(a) for a in self.axes)
        except (TypeError, ValueError):
            raise ProblemError("axes", f"expected three state axes, got {self.axes!r}") from None
        if len(axes) != 3 or len(set(axes)) != 3 or min(axes) < 0:
            raise ProblemError("axes", f"expected three different state axes (whole numbers >= 0), got {self.axes!r}")
        object.__setattr__(self, "axes", axes)
        velocity = (0.0, 0.0, 0.0) if self.velocity is None else floats(self.velocity, "velocity")
        if len(velocity) != 3:
            raise ProblemError("velocity", f"has {len(velocity)} entries; a mesh moves in its 3 axes")
        object.__setattr__(self, "velocity", velocity)

    def __eq__(self, other) -> bool:
        return (isinstance(other, Mesh) and self.axes == other.axes and self.velocity == other.velocity
                and np.array_equal(self.vertices, other.vertices) and np.array_equal(self.faces, other.faces))

    def __hash__(self) -> int:
        return hash((self.axes, self.velocity, self.vertices.tobytes(), self.faces.tobytes()))

    def __repr__(self) -> str:
        where = f" from {self.source}" if self.source else ""
        return f"Mesh({len(self.faces)} faces{where}, axes={self.axes}, velocity={self.velocity})"

    @property
    def ndim(self) -> int:
        return max(self.axes) + 1

    @property
    def tested_axes(self) -> set[int]:
        return set(self.axes)

    # NumPy side ----------------------------------------------------------------------------------
    def _local(self, states: np.ndarray, t: float) -> np.ndarray:
        states = np.asarray(states, dtype=np.float64)
        return states[..., list(self.axes)] - t * np.asarray(self.velocity)

    def winding_number(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """The generalised winding number (Jacobson et al. 2013): the solid angles of the faces seen
        from each point over 4π (1 inside a closed outward mesh, 0 outside)."""
        p = self._local(states, t)
        flat = p.reshape(-1, 3)
        out = np.zeros(flat.shape[0])
        tri = self.vertices[self.faces]
        step = max(1, _CHUNK // len(tri))
        for s in range(0, flat.shape[0], step):
            a, b, c = (tri[None, :, k, :] - flat[s : s + step, None, :] for k in range(3))
            la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
            det = np.einsum("ijk,ijk->ij", a, np.cross(b, c))
            den = la * lb * lc + np.einsum("ijk,ijk->ij", a, b) * lc + np.einsum("ijk,ijk->ij", b, c) * la \
                + np.einsum("ijk,ijk->ij", c, a) * lb
            out[s : s + step] = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)
        return out.reshape(p.shape[:-1])

    def distance(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """The Euclidean distance to the nearest triangle (Ericson's closest point, exact)."""
        p = self._local(states, t)
        flat = p.reshape(-1, 3)
        out = np.empty(flat.shape[0])
        tri = self.vertices[self.faces]
        step = max(1, _CHUNK // len(tri))
        for s in range(0, flat.shape[0], step):
            q = _closest_on_triangles(flat[s : s + step], tri)
            out[s : s + step] = np.sqrt(np.min(np.sum((q - flat[s : s + step, None, :]) ** 2, axis=-1), axis=1))
        return out.reshape(p.shape[:-1])

    @property
    def surface(self) -> float:
        """The thickness of the surface (points this close to a triangle are outside)."""
        return float(np.float32(SURFACE * np.linalg.norm(self.vertices.max(axis=0) - self.vertices.min(axis=0))))

    def contains(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        return (self.winding_number(states, t) >= 0.5) & (self.distance(states, t) > self.surface)

    def signed_distance(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        d = self.distance(states, t)
        return np.where(self.winding_number(states, t) >= 0.5, -d, d)

    def bounds(self, t: float = 0) -> tuple[np.ndarray, np.ndarray]:
        lo = np.full(self.ndim, -np.inf)
        hi = np.full(self.ndim, np.inf)
        shift = t * np.asarray(self.velocity)
        lo[list(self.axes)] = self.vertices.min(axis=0) + shift
        hi[list(self.axes)] = self.vertices.max(axis=0) + shift
        return lo, hi

    # Kernel data -----------------------------------------------------------------------------------
    @staticmethod
    def row_width(n: int) -> int:
        return ROW

    def pack(self, n: int) -> np.ndarray:
        if self.ndim > n:
            raise ProblemError("axes", f"names axis {max(self.axes)} but the state has {n}")
        return np.asarray([*self.axes, *self.velocity, *self.vertices.min(axis=0), *self.vertices.max(axis=0),
                           len(self.faces), len(self.vertices), self.surface], dtype=np.float32)

    def side_arrays(self) -> dict[str, np.ndarray]:
        return {"vertices": self.vertices, "faces": self.faces}

    @classmethod
    def from_row(cls, row: np.ndarray, n: int, side: dict | None = None) -> "Mesh":
        row = np.asarray(row, dtype=np.float64)
        if row.size != ROW or not np.all(np.isfinite(row)):
            raise ProblemError("row", f"expected {ROW} finite numbers")
        if side is None or "vertices" not in side or "faces" not in side:
            raise ProblemError("vertices", "a mesh's row needs its vertices and faces beside it")
        faces = np.asarray(side["faces"])
        if faces.dtype.kind == "f":
            if not np.all(np.isfinite(faces)) or not np.all(faces == np.rint(faces)) or np.any(np.abs(faces) > 2**31):
                raise ProblemError("faces", "must be whole-number vertex indices")
            faces = faces.astype(np.int64)
        if not all(a.is_integer() for a in row[:3]):
            raise ProblemError("axes", f"must be whole numbers, got {row[:3].tolist()}")
        mesh = cls(side["vertices"], faces, tuple(int(a) for a in row[:3]), tuple(row[3:6]))
        if not np.array_equal(mesh.pack(n), row.astype(np.float32)):
            raise ProblemError("row", "does not match the mesh's vertices and faces")
        return mesh

    @staticmethod
    def kernel_funcs(n: int) -> KernelFuncs:
        return _mesh_funcs(n)

    def view_geometry(self, frame):
        vertices = []
        for p in self.vertices:
            state = np.zeros(frame.ndim)
            for j, a in enumerate(self.axes):
                if a < frame.ndim:
                    state[a] = p[j]
            vertices.append(frame.to_view(state))
        return (frame.g.TriangularMeshGeometry(np.asarray(vertices, np.float32), self.faces.astype(np.uint32)),
                np.eye(4))


def _closest_on_triangles(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """The closest point of every triangle (F, 3, 3) to every point (P, 3): (P, F, 3)."""
    a, b, c = tri[None, :, 0], tri[None, :, 1], tri[None, :, 2]
    p = p[:, None, :]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v, w = vb * denom, vc * denom
        out = a + ab * v[..., None] + ac * w[..., None]  # inside the face
        cases = [
            ((d1 <= 0) & (d2 <= 0), a),
            ((d3 >= 0) & (d4 <= d3), b),
            ((d6 >= 0) & (d5 <= d6), c),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * (d1 / (d1 - d3))[..., None]),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * (d2 / (d2 - d6))[..., None]),
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
             b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[..., None]),
        ]
    done = np.zeros(out.shape[:-1], dtype=bool)
    for mask, point in cases:
        take = mask & ~done
        out = np.where(take[..., None], np.broadcast_to(point, out.shape), out)
        done |= take
    return out


@functools.cache
def _mesh_funcs(n: int) -> KernelFuncs:
    import warp as wp

    from ..kernels.types import state_type

    vec = state_type(n)
    Ids = wp.array(dtype=wp.uint64)

    @wp.func
    def local(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> wp.vec3:
        return wp.vec3(y[int(rows[r, 0])] - t * rows[r, 3], y[int(rows[r, 1])] - t * rows[r, 4],
                       y[int(rows[r, 2])] - t * rows[r, 5])

    @wp.func
    def query(rows: wp.array2d(dtype=wp.float32), meshes: Ids, r: int, y: vec, t: float) -> wp.vec2:
        """(1 if the winding number is at least 1/2 else 0, distance to the nearest triangle)."""
        p = local(rows, r, y, t)
        q = wp.mesh_query_point_sign_winding_number(meshes[r], p, 1.0e30, 2.0, 0.5)
        if not q.result:
            return wp.vec2(0.0, wp.inf)
        d = wp.length(p - wp.mesh_eval_position(meshes[r], q.face, q.u, q.v))
        if q.sign < 0.0:
            return wp.vec2(1.0, d)
        return wp.vec2(0.0, d)

    @wp.func
    def inside(rows: wp.array2d(dtype=wp.float32), meshes: Ids, r: int, y: vec, t: float) -> int:
        q = query(rows, meshes, r, y, t)
        if q[0] > 0.5 and q[1] > rows[r, 14]:
            return 1
        return 0

    @wp.func
    def signed_distance(rows: wp.array2d(dtype=wp.float32), meshes: Ids, r: int, y: vec, t: float) -> float:
        q = query(rows, meshes, r, y, t)
        if q[0] > 0.5:
            return -q[1]
        return q[1]

    @wp.func
    def meets(rows: wp.array2d(dtype=wp.float32), meshes: Ids, r: int, lo: vec, hi: vec, t: float) -> int:
        """The mesh's bounding box against the box's sides on the mesh's three axes."""
        for j in range(3):
            a = int(rows[r, j])
            shift = t * rows[r, 3 + j]
            if hi[a] < rows[r, 6 + j] + shift or lo[a] > rows[r, 9 + j] + shift:
                return 0
        return 1

    return KernelFuncs(inside, signed_distance, signed_distance, meets)
