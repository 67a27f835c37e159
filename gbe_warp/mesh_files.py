"""Mesh files (STL, OBJ, PLY, GLB, … — what trimesh reads) as `Mesh` shapes, ready for the kernels.

The file's coordinates are taken as they are (a mesh carries no reliable unit), then scaled by
`scale`, rotated by `rotate` (degrees about the x, then the y, then the z axis, fixed axes,
through the origin) and moved by `translate`. Loading drops degenerate and duplicate faces and
unused vertices and orients every face consistently (outward where the mesh is closed), so an
inside-out file gives the same inside as the right one. Anything unusable is one ProblemError
naming the key: no such file, not a mesh, empty, non-finite, or more faces than MAX_MESH_FACES."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import ProblemError
from .shapes import Mesh

#: The most faces of one mesh: every test of a state against it walks a BVH of them (and the
#: host-side checks are O(faces) per point).
MAX_MESH_FACES = 200_000
#: A file's bytes a face at most (an ASCII STL facet is about 250 bytes): a larger file is refused
#: before it is read, rather than read whole to find its faces too many.
MAX_FILE_BYTES_PER_FACE = 512


def rotation(degrees: Sequence[float]) -> np.ndarray:
    """R = Rz · Ry · Rx for rotations of `degrees` = (x, y, z) about the fixed axes."""
    ax, ay, az = np.radians(np.asarray(degrees, dtype=np.float64))
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _three(value, key: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ProblemError(key, "expected 3 numbers") from None
    if arr.size != 3 or not np.all(np.isfinite(arr)):
        raise ProblemError(key, f"expected 3 finite numbers, got {np.asarray(value).tolist()}")
    return arr


def load_mesh(path, scale: float = 1.0, translate: Sequence[float] = (0.0, 0.0, 0.0),
              rotate: Sequence[float] = (0.0, 0.0, 0.0), axes: Sequence[int] = (0, 1, 2),
              velocity: Sequence[float] | None = None, max_faces: int = MAX_MESH_FACES) -> Mesh:
    """The mesh in the file at `path`, transformed (module docstring), over the state axes `axes`."""
    try:
        import trimesh
    except ImportError:
        raise ProblemError("path", "reading mesh files needs trimesh: pip install 'gbe-warp[meshes]' "
                                   "(or trimesh)") from None
    path = Path(path)
    try:
        scale = float(scale)
    except (TypeError, ValueError):
        raise ProblemError("scale", f"expected a positive number, got {scale!r}") from None
    if not np.isfinite(scale) or scale <= 0:
        raise ProblemError("scale", f"expected a positive number, got {scale}")
    shift, turn = _three(translate, "translate"), _three(rotate, "rotate")
    if not path.is_file():
        raise ProblemError("path", f"{path}: no such file")
    size, most = path.stat().st_size, MAX_FILE_BYTES_PER_FACE * max_faces + (1 << 20)
    if size > most:  # refused before trimesh reads it all into memory
        raise ProblemError("path", f"{path}: {size / 2**20:,.0f} MiB; a mesh of at most {max_faces:,} faces takes "
                                   f"at most {most / 2**20:,.0f} MiB (simplify the mesh)")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for a bad file; all mean "cannot read it"
        raise ProblemError("path", f"{path}: cannot be read as a mesh ({type(exc).__name__}: "
                                   f"{str(exc).splitlines()[0][:80] if str(exc) else 'no detail'})") from None
    vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))))
    if vertices.size == 0 or faces.size == 0:
        raise ProblemError("path", f"{path}: holds no triangles")
    if not np.all(np.isfinite(vertices)):
        raise ProblemError("path", f"{path}: has vertices that are not finite numbers")
    if len(faces) > max_faces:
        raise ProblemError("path", f"{path}: has {len(faces):,} faces; at most {max_faces:,} are supported "
                                   "(simplify the mesh)")
    mesh = trimesh.Trimesh(vertices * scale, faces, process=True)  # merges duplicate vertices
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise ProblemError("path", f"{path}: every face is degenerate (zero area)")
    trimesh.repair.fix_normals(mesh)
    placed = mesh.vertices @ rotation(turn).T + shift
    return Mesh(placed, np.asarray(mesh.faces), tuple(axes), velocity, source=path.name)


def section_rings(mesh: Mesh, height: float) -> list[np.ndarray]:
    """The closed rings where the plane z = `height` cuts the mesh (its x, y), each (k, 2): the
    triangles' crossing segments joined end to end. Under the even-odd rule the rings need no
    outer/hole labels. A ring that does not close (an open mesh) is a ProblemError."""
    v, f = mesh.vertices, mesh.faces
    above = v[:, 2] > height  # a vertex exactly on the plane counts as below: no segment degenerates
    segments = []
    for tri in f:
        side = above[tri]
        if side.all() or not side.any():
            continue
        points = []
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            if above[a] != above[b]:
                s = (height - v[a, 2]) / (v[b, 2] - v[a, 2])
                points.append(v[a, :2] + s * (v[b, :2] - v[a, :2]))
        segments.append(points)
    if not segments:
        raise ProblemError("height", f"the plane z = {height:g} does not cut the mesh (its z spans "
                                     f"{v[:, 2].min():g}..{v[:, 2].max():g})")
    key = lambda p: (round(float(p[0]), 9), round(float(p[1]), 9))  # noqa: E731
    ends: dict = {}
    for i, (p, q) in enumerate(segments):
        ends.setdefault(key(p), []).append((i, 1))
        ends.setdefault(key(q), []).append((i, 0))
    used = np.zeros(len(segments), dtype=bool)
    rings = []
    for start in range(len(segments)):
        if used[start]:
            continue
        ring, i, at = [segments[start][0]], start, 1
        used[start] = True
        while True:
            point = segments[i][at]
            nxt = [(j, e) for j, e in ends.get(key(point), []) if not used[j]]  # e: the far end
            if not nxt:
                if key(point) != key(ring[0]):
                    raise ProblemError("height", f"the section at z = {height:g} does not close (the mesh is open "
                                                 "there)")
                break
            ring.append(point)
            i, at = nxt[0]
            used[i] = True
        if len(ring) >= 3:
            rings.append(np.asarray(ring))
    return rings


def mesh_section(path, height: float = 0.0, scale: float = 1.0, translate: Sequence[float] = (0.0, 0.0, 0.0),
                 rotate: Sequence[float] = (0.0, 0.0, 0.0), axes: Sequence[int] = (0, 1),
                 velocity: Sequence[float] | None = None):
    """A 2-D world from a mesh file: the polygon (its rings by the even-odd rule) where the plane
    z = `height` cuts the mesh, placed as `load_mesh` places it, over the state axes `axes`."""
    from .shapes import Polygon

    placed = load_mesh(path, scale, translate, rotate)
    try:
        height = float(height)
    except (TypeError, ValueError):
        raise ProblemError("height", f"expected a number, got {height!r}") from None
    rings = section_rings(placed, height)
    return Polygon(rings[0], tuple(rings[1:]), tuple(axes), velocity)
