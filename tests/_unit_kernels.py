"""Small kernels that evaluate the kernels' building blocks (`wp.func`s) on arrays of inputs, one
thread per input, for the unit tests (Warp compiles kernels only from files, so they live here).

Compile time is what these tests cost on a cold cache, so each test file gets one Warp module
(`INTERPOLATION`, `OBJECTIVES`, `GEOMETRY`) holding every dimension's kernels, all defined
before the module's first launch: one C++ build per test file, however many dimensions and
functions it covers. Kernels take their data (grids, parameters, which axis or which objective
kind) as arguments; only the dimension picks a kernel."""

import functools
from types import SimpleNamespace

import warp as wp

from gbe_warp.kernels.fastdiv import divisor_magic
from gbe_warp.kernels.geometry import node_index_func, node_lookup_funcs, node_state_func, wrap_func
from gbe_warp.kernels.interpolation import blend_func, layer_func, locate_func
from gbe_warp.kernels.objectives import objective_funcs
from gbe_warp.kernels.types import disturbance_type, grid_struct, index_type, input_type, multiplier_type, state_type
from gbe_warp.objectives import KINDS

from gbe_warp.kernels.interpolation import between_layers, combine_layers, renormalised

INTERPOLATION = "gbe_unit_interpolation"
OBJECTIVES = "gbe_unit_objectives"
GEOMETRY = "gbe_unit_geometry"

#: State dimensions with interpolation and geometry kernels; 6-D (the largest state a Problem
#: takes) has only a blend kernel among the interpolation ones.
DIMS = (1, 2, 3, 4, 6)
BLEND_ONLY_DIMS = (6,)
#: (state dim, input dim) pairs with objective kernels.
OBJECTIVE_DIMS = ((1, 1), (2, 1), (3, 2), (4, 3))

F32 = wp.array(dtype=wp.float32)
I32 = wp.array(dtype=wp.int32)


# -- interpolation -------------------------------------------------------------------------------


def _interpolation_kernels(n: int) -> SimpleNamespace:
    Grid = grid_struct(n)
    vec = state_type(n)
    ivec = index_type(n)
    locate = locate_func(n)
    blend = blend_func(n)

    @wp.kernel(name=f"unit_blend_{n}", module=INTERPOLATION)
    def blend_kernel(
        grid: Grid,
        value: F32,
        base: I32,
        low: wp.array(dtype=ivec),
        high: wp.array(dtype=ivec),
        frac: wp.array(dtype=vec),
        value_out: F32,
    ):
        i = wp.tid()
        value_out[i] = blend(value, base[i], grid, low[i], high[i], frac[i])

    if n in BLEND_ONLY_DIMS:
        return SimpleNamespace(blend=blend_kernel)
    layer = _layer_on_axis_func(n, n - 1)

    @wp.kernel(name=f"unit_locate_{n}", module=INTERPOLATION)
    def locate_kernel(grid: Grid, axis: I32, y: F32, cell_out: wp.array(dtype=wp.vec4)):
        i = wp.tid()
        cell_out[i] = locate(grid, axis[i], y[i])

    @wp.kernel(name=f"unit_layer_{n}", module=INTERPOLATION)
    def layer_kernel(
        grid: Grid,
        value: F32,
        axis: I32,
        base: I32,
        low: wp.array(dtype=ivec),
        high: wp.array(dtype=ivec),
        frac: wp.array(dtype=vec),
        value_out: F32,
    ):
        i = wp.tid()
        value_out[i] = layer(axis[i], value, base[i], grid, low[i], high[i], frac[i])

    @wp.kernel(name=f"unit_interpolate_{n}", module=INTERPOLATION)
    def interpolate_kernel(grid: Grid, value: F32, y: wp.array(dtype=vec), value_out: F32):
        """V(y): locate every axis, then blend (the sweep's read of V(·, t+1)); +inf outside."""
        i = wp.tid()
        low = ivec()
        high = ivec()
        frac = vec()
        inside = int(1)
        for k in range(n):
            cell = locate(grid, k, y[i][k])
            if cell[0] == 0.0:
                inside = 0
            low[k] = int(cell[1])
            high[k] = int(cell[2])
            frac[k] = cell[3]
        if inside == 0:
            value_out[i] = wp.inf
        else:
            value_out[i] = blend(value, 0, grid, low, high, frac)

    return SimpleNamespace(locate=locate_kernel, blend=blend_kernel, layer=layer_kernel,
                           interpolate=interpolate_kernel)


def _layer_on_axis_func(n: int, axis: int):
    """`layer(axis, value, base, grid, low, high, frac)`: layer_func(n, axis) picked by a runtime
    axis (a chain of `wp.func`s, axis..0; see `_objective_values_func`)."""
    Grid = grid_struct(n)
    vec = state_type(n)
    ivec = index_type(n)
    layer = layer_func(n, axis)
    AXIS = axis
    if axis == 0:

        @wp.func
        def layer_on_axis(axis: int, value: F32, base: int, grid: Grid, low: ivec, high: ivec, frac: vec) -> float:
            s = layer(value, base, grid, low, high, frac)
            return renormalised(s[0], s[1])

        return layer_on_axis
    below = _layer_on_axis_func(n, axis - 1)

    @wp.func
    def layer_on_axis(axis: int, value: F32, base: int, grid: Grid, low: ivec, high: ivec, frac: vec) -> float:
        if axis == AXIS:
            s = layer(value, base, grid, low, high, frac)
            return renormalised(s[0], s[1])
        return below(axis, value, base, grid, low, high, frac)

    return layer_on_axis


@functools.cache
def interpolation_kernels() -> dict:
    """{n: kernels of dimension n for n in DIMS, "between_layers", "combine_layers": theirs}."""
    # Warp's default max_unroll (16) unrolls the corner loop up to 4-D, as the sweep does; the
    # 6-D one runs as a loop here (unrolled, its build alone costs seconds), the same source.
    wp.set_module_options({"enable_backward": False}, module=INTERPOLATION)

    @wp.kernel(name="unit_between_layers", module=INTERPOLATION)
    def between_kernel(z_low: F32, z_high: F32, f: F32, value_out: F32):
        i = wp.tid()
        value_out[i] = between_layers(z_low[i], z_high[i], f[i])

    @wp.kernel(name="unit_combine_layers", module=INTERPOLATION)
    def combine_kernel(low: wp.array(dtype=wp.vec2), high: wp.array(dtype=wp.vec2), f: F32, value_out: F32):
        i = wp.tid()
        value_out[i] = combine_layers(low[i], high[i], f[i])

    kernels = {n: _interpolation_kernels(n) for n in DIMS}
    kernels["between_layers"] = between_kernel
    kernels["combine_layers"] = combine_kernel
    return kernels


# -- objectives ----------------------------------------------------------------------------------


def _objective_values_func(n: int, m: int, kind: int):
    """`values(kind, x, u, w, t, horizon, z, in_target, levels, params) -> vec3` = (φ_t(x, u, d, z),
    φ_T(x, d), V where Γ(x, t) is empty) of objective KINDS[kind], d = (w,), for a runtime kind (a chain of
    `wp.func`s, kind..0; `wp.static` picks in a loop would make Warp re-generate the module's
    code to hash it at every load)."""
    vec = state_type(n)
    uvec = input_type(m)
    stage, terminal, empty = objective_funcs(KINDS[kind], n, m, 1)
    dvec = disturbance_type(1)
    KIND = kind
    if kind == 0:

        @wp.func
        def values(kind: int, x: vec, u: uvec, w: float, t: int, horizon: int, z: float, in_target: int,
                   levels: wp.vec3, params: F32) -> wp.vec3:
            return wp.vec3(stage(x, u, dvec(w), t, z, in_target, levels, params),
                           terminal(x, dvec(w), horizon, in_target, levels, params),
                           empty(x, t, in_target, levels, params))

        return values
    below = _objective_values_func(n, m, kind - 1)

    @wp.func
    def values(kind: int, x: vec, u: uvec, w: float, t: int, horizon: int, z: float, in_target: int,
               levels: wp.vec3, params: F32) -> wp.vec3:
        if kind == KIND:
            return wp.vec3(stage(x, u, dvec(w), t, z, in_target, levels, params),
                           terminal(x, dvec(w), horizon, in_target, levels, params),
                           empty(x, t, in_target, levels, params))
        return below(kind, x, u, w, t, horizon, z, in_target, levels, params)

    return values


def _objective_kernel(n: int, m: int):
    vec = state_type(n)
    uvec = input_type(m)
    values = _objective_values_func(n, m, len(KINDS) - 1)

    @wp.kernel(name=f"unit_objective_{n}_{m}", module=OBJECTIVES)
    def objective_kernel(
        kind: int,
        params: F32,
        horizon: int,
        x: wp.array(dtype=vec),
        u: wp.array(dtype=uvec),
        w: F32,
        t: I32,
        z: F32,
        in_target: I32,
        levels: wp.array(dtype=wp.vec3),
        values_out: wp.array(dtype=wp.vec3),
    ):
        """(φ_t(x, u, d, z), φ_T(x, d) (at t = horizon), V where Γ(x, t) is empty) of KINDS[kind]."""
        i = wp.tid()
        values_out[i] = values(kind, x[i], u[i], w[i], t[i], horizon, z[i], in_target[i], levels[i], params)

    return objective_kernel


@functools.cache
def objective_kernels() -> dict:
    """{(n, m): kernel for (n, m) in OBJECTIVE_DIMS}; the objective kind (index in KINDS) is an argument."""
    wp.set_module_options({"enable_backward": False}, module=OBJECTIVES)
    return {(n, m): _objective_kernel(n, m) for n, m in OBJECTIVE_DIMS}


# -- grid geometry -------------------------------------------------------------------------------


def _geometry_kernels(n: int) -> SimpleNamespace:
    Grid = grid_struct(n)
    vec = state_type(n)
    ivec = index_type(n)
    node_index = node_index_func(n)
    node_state = node_state_func(n)
    wrap = wrap_func(n)
    nearest_node, local_index = node_lookup_funcs(n)

    @wp.kernel(name=f"unit_node_{n}", module=GEOMETRY)
    def node_kernel(grid: Grid, index: I32, index_out: wp.array(dtype=ivec), state_out: wp.array(dtype=vec)):
        i = wp.tid()
        index_out[i] = node_index(grid, index[i])
        state_out[i] = node_state(grid, index[i])

    @wp.kernel(name=f"unit_wrap_{n}", module=GEOMETRY)
    def wrap_kernel(grid: Grid, y: wp.array(dtype=vec), y_out: wp.array(dtype=vec)):
        i = wp.tid()
        y_out[i] = wrap(grid, y[i])

    @wp.kernel(name=f"unit_nearest_{n}", module=GEOMETRY)
    def nearest_kernel(grid: Grid, x: wp.array(dtype=vec), index_out: wp.array(dtype=ivec), local_out: I32):
        i = wp.tid()
        j = nearest_node(grid, x[i])
        index_out[i] = j
        local_out[i] = local_index(grid, j)

    return SimpleNamespace(node=node_kernel, wrap=wrap_kernel, nearest=nearest_kernel)


@functools.cache
def geometry_kernels() -> dict:
    """{n: kernels of dimension n for n in DIMS}."""
    wp.set_module_options({"enable_backward": False}, module=GEOMETRY)
    return {n: _geometry_kernels(n) for n in DIMS}


# -- arguments and launching ---------------------------------------------------------------------

#: The fields of `grid_struct(n)` that `grid_args` fills; a field added there must be added here.
GRID_FIELDS = ("lower", "upper", "spacing", "inv_spacing", "points", "points_magic", "points_shift", "strides",
               "periodic", "clamped", "nodes", "window_start")


def grid_args(grid, window_start: int = 0, nodes: int | None = None):
    """The kernels' `GridArgs` of a `gbe_warp.Grid`, filled here from the Grid's own definitions
    (spacing, row-major strides) so that these tests need the kernels and the Grid only."""
    n = grid.ndim
    vec, ivec = state_type(n), index_type(n)
    Grid = grid_struct(n)
    assert tuple(Grid.vars) == GRID_FIELDS, f"GridArgs has fields {tuple(Grid.vars)}: update grid_args"
    g = Grid()
    g.lower = vec(*grid.lower)
    g.upper = vec(*grid.upper)
    g.spacing = vec(*grid.spacing)
    g.inv_spacing = vec(*[1.0 / s for s in grid.spacing])
    g.points = ivec(*grid.points)
    magic = [divisor_magic(p) for p in grid.points]  # fastdiv.py's: its own test checks it against //
    g.points_magic = multiplier_type(n)(*[m for m, _ in magic])
    g.points_shift = ivec(*[k for _, k in magic])
    g.strides = ivec(*grid.strides)
    g.periodic = ivec(*[int(p) for p in grid.periodic])
    g.clamped = ivec(*[int(c) for c in grid.clamped])
    g.nodes = min(grid.size, 2**31 - 1) if nodes is None else nodes
    g.window_start = window_start  # a distributed solve's window of axis-0 layers, else 0
    return g



def launch(kernel, device: str, inputs: list, outputs: list) -> list:
    """Run `kernel` with one thread per output entry. `inputs` are what the kernel takes, a
    (NumPy array, Warp dtype) pair for an array; `outputs` are (Warp dtype, length) pairs, the
    arrays it writes, returned as NumPy arrays."""
    args = [wp.array(a[0], dtype=a[1], device=device) if isinstance(a, tuple) else a for a in inputs]
    out = [wp.zeros(count, dtype=dtype, device=device) for dtype, count in outputs]
    wp.launch(kernel, dim=outputs[0][1], inputs=args + out, device=device)
    return [a.numpy() for a in out]
