"""Region shapes: the one place that registers them (base.py says what a shape provides).

Adding a shape kind: a module here with a `Shape` subclass, and its name in `SHAPES`. Every
layer — regions, kernels, the cull, memory, result files, the viewer — iterates this tuple;
its order is the order of the kinds in the kernels' packed region table."""

from .base import KernelFuncs, Shape
from .box import Box
from .mesh import Mesh
from .polygon import Polygon
from .sphere import Sphere

SHAPES: tuple[type[Shape], ...] = (Sphere, Box, Polygon, Mesh)

__all__ = ["SHAPES", "Box", "KernelFuncs", "Mesh", "Polygon", "Shape", "Sphere", "shape_kind"]


def shape_kind(kind: str) -> type[Shape]:
    for shape in SHAPES:
        if shape.kind == kind:
            return shape
    raise KeyError(kind)
