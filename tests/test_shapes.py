"""Region shapes (gbe_warp/shapes) and their regions, on both sides: the NumPy methods and the
kernels' `wp.func`s (kernels/regions.py), against float64 formulas written here.

References: a sphere is |y − c(t)| < r over its first k axes, c(t) = center + t·velocity
(signed distance |y − c(t)| − r, level |y − c(t)|² − r²); a box is lower + t·v < y < upper + t·v
on its first k axes, with the standard Euclidean box SDF written about its centre and half
sizes (negative inside) as signed distance and as level. Kernels run in float32: contains is
compared exactly at points further than `SURFACE` from every surface, values with explicit
float32 tolerances. The cull (candidates, then in_candidates) must answer exactly as contains
does, in float32, for every point of the box it was built for.

Kernel compile time is what this file costs cold: one kernel per state dimension, all in one
module (tests/_shape_kernels.py); every case is data."""

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj
from gbe_warp.args import region_args
from gbe_warp.errors import ProblemError
from gbe_warp.kernels.regions import CANDIDATES, candidate_type, starts_type
from gbe_warp.regions import Region
from gbe_warp.results import region_tables
from gbe_warp.shapes import SHAPES, Box, Shape, Sphere, shape_kind

import _shape_kernels as sk

#: Points closer than this to a shape's surface are left out of the exact contains comparison.
SURFACE = 1.0e-4
#: float32 tolerances of the kernels' signed distance and level at |y| ≲ 4 (a few ulps of 16).
DISTANCE_TOL = {"rtol": 1e-6, "atol": 1e-5}
LEVEL_TOL = {"rtol": 1e-5, "atol": 2e-5}
TIMES = (0.0, 1.0, 2.5, 3.75, 6.125)


# -- float64 references ------------------------------------------------------------------------


def _times(t, count):
    return np.broadcast_to(np.asarray(t, dtype=np.float64), (count,))[:, None]


def ref_inside(shape, y, t):
    """Strictly inside, over the shape's first k axes; t scalar or one per point."""
    y = np.asarray(y, dtype=np.float64)
    tt = _times(t, y.shape[0])
    if isinstance(shape, Sphere):
        k = len(shape.center)
        d = y[:, :k] - (np.array(shape.center) + tt * np.array(shape.velocity))
        return np.einsum("ij,ij->i", d, d) < shape.radius**2
    k = len(shape.lower)
    shift = tt * np.array(shape.velocity)
    return np.all((y[:, :k] > np.array(shape.lower) + shift) & (y[:, :k] < np.array(shape.upper) + shift), axis=1)


def ref_signed_distance(shape, y, t):
    y = np.asarray(y, dtype=np.float64)
    tt = _times(t, y.shape[0])
    if isinstance(shape, Sphere):
        k = len(shape.center)
        return np.linalg.norm(y[:, :k] - (np.array(shape.center) + tt * np.array(shape.velocity)), axis=1) - shape.radius
    k = len(shape.lower)
    lower, upper = np.array(shape.lower), np.array(shape.upper)
    centre = (lower + upper) / 2 + tt * np.array(shape.velocity)
    q = np.abs(y[:, :k] - centre) - (upper - lower) / 2
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def ref_level(shape, y, t):
    if isinstance(shape, Sphere):
        return (ref_signed_distance(shape, y, t) + shape.radius) ** 2 - shape.radius**2
    return ref_signed_distance(shape, y, t)


def ref_bounds(shape, t):
    if isinstance(shape, Sphere):
        c = np.array(shape.center) + t * np.array(shape.velocity)
        return c - shape.radius, c + shape.radius
    v = t * np.array(shape.velocity)
    return np.array(shape.lower) + v, np.array(shape.upper) + v


def ref_region(shapes, y, t):
    """contains (any), keep-in value (max level, -inf if none), signed distance (min, +inf)."""
    count = np.asarray(y).shape[0]
    inside = np.zeros(count, dtype=bool)
    keep_in = np.full(count, -np.inf)
    distance = np.full(count, np.inf)
    for s in shapes:
        inside |= ref_inside(s, y, t)
        keep_in = np.maximum(keep_in, ref_level(s, y, t))
        distance = np.minimum(distance, ref_signed_distance(s, y, t))
    return inside, keep_in, distance


def ref_box_gap(shape, lo, hi, t):
    """(surely meets, surely misses) of the closed box [lo, hi] and the open shape, by a margin."""
    eps = 1.0e-4
    k = shape.ndim
    lo, hi = np.asarray(lo, dtype=np.float64)[:k], np.asarray(hi, dtype=np.float64)[:k]
    if isinstance(shape, Sphere):
        c = np.array(shape.center) + t * np.array(shape.velocity)
        gap = np.linalg.norm(np.clip(c, lo, hi) - c) - shape.radius
        return gap < -eps, gap > eps
    slo, shi = ref_bounds(shape, t)
    return bool(np.all((hi > slo + eps) & (lo < shi - eps))), bool(np.any((hi < slo - eps) | (lo > shi + eps)))


# -- shapes of the tests -----------------------------------------------------------------------


def scene(n: int) -> list[Shape]:
    """Spheres and boxes over k = 1..n axes, static and moving, one of radius 0."""
    shapes = [
        Sphere([0.3] + [0.1] * (n - 1), 0.45),
        Sphere([-1.0] + [0.6] * (n - 1), 0.35, velocity=[0.2] + [-0.15] * (n - 1)),
        Sphere([1.2] * n, 0.0),
        Box([-1.6] + [-1.5] * (n - 1), [-1.05] + [0.4] * (n - 1)),
        Box([0.5] + [-1.2] * (n - 1), [0.95] + [-0.3] * (n - 1), velocity=[-0.1] + [0.12] * (n - 1)),
    ]
    if n >= 2:
        shapes += [Sphere([-0.4], 0.2, velocity=[0.3]),  # an interval of axis 0 (slab), moving
                   Box([1.3], [1.7], velocity=[-0.2])]
    if n >= 3:
        shapes += [Sphere([0.8, 1.0], 0.5, velocity=[0.0, -0.25]),  # a disc of axes 0, 1
                   Box([-0.5, 1.1], [0.2, 1.9])]
    return shapes


def sample_points(shapes, n, count, rng):
    """Uniform points in [-2.5, 2.5]^n, half of them near a random shape's bounds at t; float32."""
    t = rng.choice(TIMES, size=count)
    y = rng.uniform(-2.5, 2.5, size=(count, n))
    for i in range(count // 2):
        s = shapes[rng.integers(len(shapes))]
        lo, hi = ref_bounds(s, t[i])
        pad = 0.2 * (hi - lo) + 0.05
        y[i, : s.ndim] = rng.uniform(lo - pad, hi + pad)
    return y.astype(np.float32).astype(np.float64), t.astype(np.float32).astype(np.float64)


def away_from_surfaces(shapes, y, t):
    far = np.ones(y.shape[0], dtype=bool)
    for s in shapes:
        far &= np.abs(ref_signed_distance(s, y, t)) > SURFACE
    return far


def run_region(shapes, n, y, t, device, lo=None, hi=None):
    return sk.evaluate(region_args(Region(shapes=shapes), n, device), n, y, t, lo, hi, device=device)


# == 1. NumPy side of each kind =================================================================

NUMPY_SHAPES = [
    Sphere([0.5, -0.25, 1.0], 0.75),
    Sphere([0.5, -0.25, 1.0], 0.75, velocity=[0.25, 0.0, -0.5]),
    Sphere([0.5, -0.25], 1.25, velocity=[-0.5, 0.125]),
    Sphere([-0.75], 0.5, velocity=[0.5]),
    Sphere([0.0, 0.0, 0.0], 0.0),
    Box([-1.0, -0.5, 0.0], [0.5, 0.25, 2.0]),
    Box([-1.0, -0.5, 0.0], [0.5, 0.25, 2.0], velocity=[0.25, -0.125, 0.0]),
    Box([-0.25, 0.5], [1.5, 0.75], velocity=[0.0, -0.25]),
    Box([0.125], [0.375], velocity=[-0.5]),
]


def surface_points(shape, t):
    """Points exactly on the surface at t (the shapes' numbers are dyadic: no rounding): a
    sphere's c(t) ± r·e_j, a box's corners and face centres."""
    k = shape.ndim
    if isinstance(shape, Sphere):
        c = np.array(shape.center) + t * np.array(shape.velocity)
        return np.concatenate([c + shape.radius * np.eye(k), c - shape.radius * np.eye(k)])
    lo, hi = ref_bounds(shape, t)
    grid = np.array(np.meshgrid(*[[0, 1, 2]] * k, indexing="ij")).reshape(k, -1).T
    grid = grid[np.any(grid != 1, axis=1)]  # not the centre
    return np.choose(grid, [lo, (lo + hi) / 2, hi])


@pytest.mark.parametrize("shape", NUMPY_SHAPES, ids=repr)
@pytest.mark.parametrize("t", [0.0, 1.0, 3.5])
def test_numpy_side_matches_formulas(shape, t):
    rng = np.random.default_rng(7)
    lo, hi = ref_bounds(shape, t)
    y = rng.uniform(-3.0, 3.0, size=(4000, 3))
    y[:2000, : shape.ndim] = rng.uniform(lo - 0.3, hi + 0.3, size=(2000, shape.ndim))
    on = surface_points(shape, t)
    y[-len(on):, : shape.ndim] = on
    inside = ref_inside(shape, y, t)
    assert not inside[-len(on):].any()
    if getattr(shape, "radius", 1.0) > 0:
        assert 0 < inside.sum() < len(y)
    np.testing.assert_array_equal(shape.contains(y, t), inside)
    np.testing.assert_allclose(shape.signed_distance(y, t), ref_signed_distance(shape, y, t), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(shape.level(y, t), ref_level(shape, y, t), rtol=1e-12, atol=1e-12)
    far = np.abs(ref_signed_distance(shape, y, t)) > 1e-9
    np.testing.assert_array_equal(shape.contains(y, t)[far], (ref_signed_distance(shape, y, t) < 0)[far])
    got_lo, got_hi = shape.bounds(t)
    np.testing.assert_allclose(got_lo, lo, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_hi, hi, rtol=0, atol=1e-12)
    inner = y[inside, : shape.ndim]
    assert np.all(inner >= got_lo) and np.all(inner <= got_hi)


@pytest.mark.parametrize("shape", NUMPY_SHAPES, ids=repr)
def test_moving_shape_is_the_static_one_translated(shape):
    rng = np.random.default_rng(3)
    y = rng.uniform(-2.0, 2.0, size=(2000, 3))
    t = 2.5
    shift = np.zeros(3)
    shift[: shape.ndim] = t * np.array(shape.velocity)
    np.testing.assert_array_equal(shape.contains(y + shift, t), shape.contains(y, 0.0))
    np.testing.assert_allclose(shape.signed_distance(y + shift, t), shape.signed_distance(y, 0.0), atol=1e-12)
    assert shape.moving == bool(np.any(np.array(shape.velocity) != 0))


@pytest.mark.parametrize("shape", [Sphere([0.5, -0.25], 0.75, velocity=[0.25, 0.5]),
                                   Box([-0.5, 0.25], [0.5, 1.0], velocity=[-0.25, 0.125]),
                                   Sphere([1.0], 0.5), Box([0.5], [0.75])], ids=repr)
def test_shapes_over_fewer_axes_test_only_their_axes(shape):
    """A circle (interval, slab) in a 3-D state: later coordinates change nothing."""
    rng = np.random.default_rng(11)
    y = rng.uniform(-2.0, 2.0, size=(3000, 3))
    y2 = y.copy()
    y2[:, shape.ndim:] = rng.uniform(-50.0, 50.0, size=(3000, 3 - shape.ndim))
    for t in (0.0, 1.5):
        np.testing.assert_array_equal(shape.contains(y, t), shape.contains(y2, t))
        np.testing.assert_array_equal(shape.contains(y, t), shape.contains(y[:, : shape.ndim], t))
        np.testing.assert_allclose(shape.signed_distance(y, t), shape.signed_distance(y2, t), atol=1e-12)
        np.testing.assert_allclose(shape.level(y, t), shape.level(y2, t), atol=1e-12)


def test_surface_is_outside():
    """Points exactly on the surface (dyadic numbers: exact) are outside, at distance 0; 1e-9
    further in they are inside."""
    sphere = Sphere([0.5, -0.25], 0.75, velocity=[0.25, 0.0])  # c(2) = (1, -0.25)
    on = np.array([[1.75, -0.25], [0.25, -0.25], [1.0, 0.5], [1.0, -1.0]])
    assert not sphere.contains(on, 2.0).any()
    np.testing.assert_array_equal(sphere.signed_distance(on, 2.0), 0.0)
    np.testing.assert_array_equal(sphere.level(on, 2.0), 0.0)
    within = on + 1e-9 * np.sign(np.array([1.0, -0.25]) - on)
    assert sphere.contains(within, 2.0).all()

    box = Box([-0.5, 0.25], [0.5, 1.0], velocity=[-0.25, 0.125])  # at t = 2: [-1, 0] x [0.5, 1.25]
    faces = np.array([[-1.0, 0.75], [0.0, 0.75], [-0.5, 0.5], [-0.5, 1.25], [-1.0, 0.5], [0.0, 1.25]])
    assert not box.contains(faces, 2.0).any()
    np.testing.assert_array_equal(box.signed_distance(faces, 2.0), 0.0)
    assert box.contains(faces + 1e-9 * np.sign(np.array([-0.5, 0.875]) - faces), 2.0).all()
    assert not Sphere([0.0], 0.0).contains(np.zeros((1, 1))).any()


@pytest.mark.parametrize("build, key", [
    (lambda: Sphere([0.0, 0.0], -0.5), "radius"),
    (lambda: Sphere([0.0, 0.0], np.inf), "radius"),
    (lambda: Sphere([0.0, 0.0], np.nan), "radius"),
    (lambda: Sphere([0.0, 0.0], "big"), "radius"),
    (lambda: Sphere([0.0, np.nan], 1.0), "center"),
    (lambda: Sphere([0.0, np.inf], 1.0), "center"),
    (lambda: Sphere([], 1.0), "center"),
    (lambda: Sphere([[0.0, 1.0]], 1.0), "center"),
    (lambda: Sphere([0.0, 0.0], 1.0, velocity=[1.0]), "velocity"),
    (lambda: Sphere([0.0], 1.0, velocity=[1.0, 0.0]), "velocity"),
    (lambda: Sphere([0.0, 0.0], 1.0, velocity=[0.0, np.nan]), "velocity"),
    (lambda: Box([0.0, 0.0], [1.0, 0.0]), "upper"),
    (lambda: Box([0.0, 2.0], [1.0, 1.0]), "upper"),
    (lambda: Box([0.0, 0.0], [1.0]), "upper"),
    (lambda: Box([0.0, -np.inf], [1.0, 1.0]), "lower"),
    (lambda: Box([0.0, np.nan], [1.0, 1.0]), "lower"),
    (lambda: Box([0.0, 0.0], [1.0, np.inf]), "upper"),
    (lambda: Box([], []), "lower"),
    (lambda: Box([0.0, 0.0], [1.0, 1.0], velocity=[0.5]), "velocity"),
    (lambda: Box([0.0], [1.0], velocity=[np.inf]), "velocity"),
])
def test_invalid_shapes_name_the_key(build, key):
    with pytest.raises(ProblemError) as err:
        build()
    assert err.value.key == key


def test_constructors_normalise():
    s = Sphere(np.array([1, 2]), 0)
    assert s.center == (1.0, 2.0) and s.radius == 0.0 and s.velocity == (0.0, 0.0) and not s.moving
    assert all(type(v) is float for v in (*s.center, s.radius, *s.velocity))
    b = Box([0, 1], [2, 3], velocity=(0, -1))
    assert b.lower == (0.0, 1.0) and b.upper == (2.0, 3.0) and b.velocity == (0.0, -1.0) and b.moving
    assert Sphere([0.0], 1.0, velocity=[0.0]) == Sphere([0.0], 1.0) and hash(Box([0], [1])) == hash(Box([0.0], [1.0]))


# == 2. pack / from_row ==========================================================================


def expected_row(shape, n):
    """The documented layouts, written out: sphere center | velocity | mask | radius; box
    lower | upper | velocity, untested axes -inf | +inf | 0."""
    k = shape.ndim
    if isinstance(shape, Sphere):
        pad = [0.0] * (n - k)
        return np.array([*shape.center, *pad, *shape.velocity, *pad, *[1.0] * k, *pad, shape.radius], dtype=np.float32)
    return np.array([*shape.lower, *[-np.inf] * (n - k), *shape.upper, *[np.inf] * (n - k),
                     *shape.velocity, *[0.0] * (n - k)], dtype=np.float32)


def dyadic_shapes(n):
    """Shapes over k = 1..n axes, static and moving, with float32-exact numbers."""
    shapes = []
    for k in range(1, n + 1):
        c = [0.5 * (j + 1) - 1.25 for j in range(k)]
        v = [0.125 * (-1) ** j for j in range(k)]
        shapes += [Sphere(c, 0.375), Sphere(c, 1.5, velocity=v), Sphere(c, 0.0),
                   Box(c, [x + 0.75 for x in c]), Box(c, [x + 2.0 for x in c], velocity=v)]
    return shapes


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_pack_and_from_row_round_trip(n):
    for shape in dyadic_shapes(n):
        kind = type(shape)
        row = shape.pack(n)
        assert row.dtype == np.float32 and row.shape == (kind.row_width(n),)
        np.testing.assert_array_equal(row, expected_row(shape, n))
        back = kind.from_row(row, n)
        assert back == shape and type(back) is kind
        assert kind.check_row(row, n) is None


@pytest.mark.parametrize("n", [2, 3])
def test_round_trip_is_float32_exact(n):
    """Numbers that are not float32 come back rounded to float32, nothing else changes."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        k = int(rng.integers(1, n + 1))
        c = rng.uniform(-3, 3, k)
        for shape in (Sphere(c, rng.uniform(0, 2), velocity=rng.uniform(-1, 1, k)),
                      Box(c, c + rng.uniform(0.01, 2, k), velocity=rng.uniform(-1, 1, k))):
            back = type(shape).from_row(shape.pack(n), n)
            assert back.ndim == shape.ndim
            for field in ("center", "radius", "velocity", "lower", "upper"):
                if hasattr(shape, field):
                    np.testing.assert_array_equal(np.float32(getattr(back, field)), np.float32(getattr(shape, field)))
            np.testing.assert_array_equal(back.pack(n), shape.pack(n))


def _tampered(kind, n, change):
    row = (Sphere([0.25] * n, 0.5) if kind is Sphere else Box([0.0] * n, [1.0] * n)).pack(n).astype(np.float64)
    change(row)
    return row


def _set(start, values):
    def change(row):
        row[start: start + len(values)] = values
    return change


N = 3
TAMPERED = {
    # sphere axis mask (row[2n:3n]) not leading ones
    "sphere mask 1 0 1": (Sphere, _set(2 * N, [1, 0, 1])),
    "sphere mask 0 1 1": (Sphere, _set(2 * N, [0, 1, 1])),
    "sphere mask 0 0 1": (Sphere, _set(2 * N, [0, 0, 1])),
    "sphere mask 0 0 0": (Sphere, _set(2 * N, [0, 0, 0])),
    "sphere mask 2 0 0": (Sphere, _set(2 * N, [2, 0, 0])),
    "sphere mask 1 0.5 0.5": (Sphere, _set(2 * N, [1, 0.5, 0.5])),
    "sphere radius negative": (Sphere, _set(3 * N, [-0.5])),
    "sphere radius nan": (Sphere, _set(3 * N, [np.nan])),
    "sphere center nan": (Sphere, _set(0, [np.nan])),
    "sphere velocity inf": (Sphere, _set(N + 1, [np.inf])),
    # box finite on the first k axes only, lower < upper
    "box finite on axis 1 only": (Box, lambda r: (_set(0, [-np.inf, 0, -np.inf])(r), _set(N, [np.inf, 1, np.inf])(r))),
    "box finite on axes 0 and 2": (Box, lambda r: (_set(1, [-np.inf])(r), _set(N + 1, [np.inf])(r))),
    "box finite on axis 2 only": (Box, lambda r: (_set(0, [-np.inf] * 2)(r), _set(N, [np.inf] * 2)(r))),
    "box all infinite": (Box, lambda r: (_set(0, [-np.inf] * 3)(r), _set(N, [np.inf] * 3)(r))),
    "box lower above upper": (Box, _set(0, [2.0])),
    "box lower equals upper": (Box, _set(1, [1.0])),
    "box half-infinite axis": (Box, _set(N + 2, [np.inf])),
    "box lower -inf, upper finite": (Box, _set(0, [-np.inf])),
    "box lower nan": (Box, _set(0, [np.nan])),
    "box velocity nan": (Box, _set(2 * N, [np.nan])),
}


@pytest.mark.parametrize("name", TAMPERED)
def test_from_row_rejects_tampered_rows(name):
    kind, change = TAMPERED[name]
    row = _tampered(kind, N, change)
    with pytest.raises(ProblemError):
        kind.from_row(row, N)
    assert isinstance(kind.check_row(row, N), str)


NON_CANONICAL = {
    "sphere mask 1 1 0.4": (Sphere, _set(2 * N, [1, 1, 0.4])),
    "sphere mask 1 0.4 0": (Sphere, _set(2 * N, [1, 0.4, 0])),
    "sphere mask 1 1 -0.3": (Sphere, _set(2 * N, [1, 1, -0.3])),
    "sphere center on an untested axis": (Sphere, lambda r: (_set(2 * N, [1, 0, 0])(r), _set(2, [np.nan])(r))),
    "sphere velocity on an untested axis": (Sphere, lambda r: (_set(2 * N, [1, 1, 0])(r), _set(N + 2, [0.5])(r))),
    "box velocity on an untested axis": (Box, lambda r: (_set(2, [-np.inf])(r), _set(N + 2, [np.inf])(r),
                                                         _set(2 * N + 2, [0.5])(r))),
}


@pytest.mark.parametrize("name", NON_CANONICAL)
def test_from_row_accepts_only_packed_rows(name):
    """A row from_row accepts is the pack of the shape it returns (else the kernels, which read
    the row, and the viewer, which reads the shape, see different shapes)."""
    kind, change = NON_CANONICAL[name]
    row = _tampered(kind, N, change)
    try:
        shape = kind.from_row(row, N)
    except ProblemError:
        return
    np.testing.assert_array_equal(shape.pack(N), row.astype(np.float32))


@pytest.mark.parametrize("mask", [[np.nan, 0, 0], [1, np.inf, 0]], ids=["nan", "inf"])
def test_from_row_non_finite_mask_is_a_problem_error(mask):
    row = _tampered(Sphere, N, _set(2 * N, mask))
    with pytest.raises(ProblemError):
        Sphere.from_row(row, N)


@pytest.mark.parametrize("shape", [Sphere([0.0, 0.0, 1.0], 0.5), Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])], ids=repr)
def test_pack_rejects_too_few_state_axes(shape):
    with pytest.raises(ProblemError):
        shape.pack(2)


# == 3. kernel side: contains, keep_in_value, signed_distance ====================================


def _check_kernel_region(shapes, n, device, count=3000, seed=0):
    rng = np.random.default_rng(seed)
    pool = shapes or scene(n)
    y, t = sample_points(pool, n, count, rng)
    got = run_region(shapes, n, y, t, device)
    inside, keep_in, distance = ref_region(shapes, y, t)
    region = Region(shapes=shapes)
    for time in np.unique(t):
        at = t == time
        np.testing.assert_array_equal(region.contains(y[at], time), inside[at])
        np.testing.assert_allclose(region.keep_in_value(y[at], time), keep_in[at], rtol=1e-12, atol=1e-12)
        sd = np.min([s.signed_distance(y[at], time) for s in shapes], axis=0) if shapes else np.inf
        np.testing.assert_allclose(sd, distance[at], rtol=1e-12, atol=1e-12)
    far = away_from_surfaces(shapes, y, t)
    assert far.mean() > 0.9
    np.testing.assert_array_equal(got["contains"][far], inside[far].astype(np.int32))
    np.testing.assert_allclose(got["keep_in"], keep_in, **LEVEL_TOL)
    np.testing.assert_allclose(got["distance"], distance, **DISTANCE_TOL)
    return inside


@pytest.mark.parametrize("n", sk.DIMS)
def test_kernel_region_matches_numpy(device, n):
    """Every shape of the scene together: union, max of levels, min of distances."""
    inside = _check_kernel_region(scene(n), n, device, count=6000)
    assert 0.1 < inside.mean() < 0.9


@pytest.mark.parametrize("n", sk.DIMS)
def test_kernel_each_shape_alone(device, n):
    """Each kind's own inside / level / signed_distance, one shape at a time (a union hides a
    shape's error behind its neighbours)."""
    for i, shape in enumerate(scene(n)):
        inside = _check_kernel_region([shape], n, device, count=1500, seed=i)
        assert inside.any() or getattr(shape, "radius", 1.0) == 0.0


@pytest.mark.parametrize("n", sk.DIMS)
def test_kernel_kinds_in_any_order(device, n):
    """Only spheres, only boxes, and all shapes given in reverse: the kinds' row ranges."""
    shapes = scene(n)
    _check_kernel_region([s for s in shapes if isinstance(s, Sphere)], n, device, seed=1)
    _check_kernel_region([s for s in shapes if isinstance(s, Box)], n, device, seed=2)
    _check_kernel_region(shapes[::-1], n, device, seed=3)


@pytest.mark.parametrize("n", sk.DIMS)
def test_kernel_surface_is_outside(device, n):
    """On the surface (float32-exact dyadic points) is outside at distance 0, in the kernels too;
    1e-3 further in is inside."""
    for shape in (s for s in NUMPY_SHAPES if s.ndim <= n and getattr(s, "radius", 1.0) > 0):
        for t in (0.0, 1.0, 3.5):
            surface = surface_points(shape, t)
            on = np.zeros((len(surface), n))
            on[:, : shape.ndim] = surface
            got = run_region([shape], n, on, t, device)
            np.testing.assert_array_equal(got["contains"], 0)
            np.testing.assert_array_equal(got["distance"], 0.0)
            np.testing.assert_array_equal(got["keep_in"], 0.0)
            lo, hi = ref_bounds(shape, t)
            inward = on.copy()
            inward[:, : shape.ndim] += 1e-3 * np.sign((lo + hi) / 2 - surface)
            np.testing.assert_array_equal(run_region([shape], n, inward, t, device)["contains"], 1)


@pytest.mark.parametrize("n", sk.DIMS)
def test_kernel_empty_region(device, n):
    rng = np.random.default_rng(4)
    y, t = sample_points(scene(n), n, 500, rng)
    got = run_region([], n, y, t, device)
    np.testing.assert_array_equal(got["contains"], 0)
    np.testing.assert_array_equal(got["keep_in"], -np.inf)
    np.testing.assert_array_equal(got["distance"], np.inf)
    np.testing.assert_array_equal(got["culled"], 0)
    np.testing.assert_array_equal(got["candidates"][:, 1], 0)
    assert not Region().contains(y).any() and np.all(Region().keep_in_value(y) == -np.inf)


# == 4. the cull ================================================================================


def query_boxes(shapes, n, count, rng, near=True, half=0.6):
    """Random boxes [lo, hi] (float32; some axes of zero width) at random times, half of them
    centred near a shape."""
    t = rng.choice(TIMES, size=count)
    centre = rng.uniform(-2.5, 2.5, size=(count, n))
    if near and shapes:
        for b in range(count // 2):
            s = shapes[rng.integers(len(shapes))]
            lo, hi = ref_bounds(s, t[b])
            centre[b, : s.ndim] = rng.uniform(lo - 0.1, hi + 0.1)
    width = rng.uniform(0.0, half, size=(count, n)) * (rng.random((count, n)) > 0.15)
    lo = (centre - width).astype(np.float32)
    hi = (centre + width).astype(np.float32)
    return lo, hi, t.astype(np.float32)


def points_in_boxes(lo, hi, per_box, rng):
    """per_box random points of each box and its 2^n corners, all in [lo, hi] in float32."""
    count, n = lo.shape
    corners = np.array(np.meshgrid(*[[0.0, 1.0]] * n, indexing="ij")).reshape(n, -1).T
    u = np.concatenate([rng.random((count, per_box, n)), np.broadcast_to(corners, (count, len(corners), n))], axis=1)
    lo64, hi64 = lo.astype(np.float64)[:, None], hi.astype(np.float64)[:, None]
    y = (lo64 + u * (hi64 - lo64)).astype(np.float32)
    y = np.clip(y, lo[:, None], hi[:, None])
    m = y.shape[1]
    return y.reshape(-1, n), np.repeat(np.arange(count), m)


def check_cull(shapes, n, lo, hi, t, device, per_box=12, seed=0):
    """Culled == contains at every point of every box; the candidate list holds every shape that
    surely meets the box, none that surely misses it, and overflows only when it must."""
    rng = np.random.default_rng(seed)
    y, box = points_in_boxes(lo, hi, per_box, rng)
    got = run_region(shapes, n, y, t[box], device, lo[box], hi[box])
    np.testing.assert_array_equal(got["culled"], got["contains"])
    region = Region(shapes=shapes)  # the kernels' row order
    cand = got["candidates"]
    first = np.searchsorted(box, np.arange(len(lo)))
    counts = cand[first, 1]
    for b, i in enumerate(first):
        assert np.all(cand[box == b] == cand[i]), "one box, one candidate list"
        meets, misses = zip(*(ref_box_gap(s, lo[b], hi[b], float(t[b])) for s in region.shapes))
        count = int(cand[i, 1])
        assert cand[i, 0] == 0
        if count < 0:
            assert count == -1 and sum(not m for m in misses) > CANDIDATES
            continue
        assert sum(meets) <= CANDIDATES
        listed = set(cand[i, 2: 2 + count].tolist())
        assert len(listed) == count
        assert {r for r, m in enumerate(meets) if m} <= listed
        assert not {r for r, m in enumerate(misses) if m} & listed
    inside = ref_region(shapes, y, t[box].astype(np.float64))[0]
    far = away_from_surfaces(shapes, y, t[box].astype(np.float64))
    np.testing.assert_array_equal(got["culled"][far], inside[far])
    return counts, got["contains"]


@pytest.mark.parametrize("n", sk.DIMS)
def test_cull_answers_as_contains(device, n):
    shapes = scene(n)
    rng = np.random.default_rng(20 + n)
    lo, hi, t = query_boxes(shapes, n, 300, rng)
    counts, contains = check_cull(shapes, n, lo, hi, t, device)
    assert (counts == 0).any() and (counts >= 2).any() and contains.any() and not contains.all()


@pytest.mark.parametrize("n", sk.DIMS)
def test_cull_overflows_to_test_all(device, n):
    """More than CANDIDATES shapes near the origin, of both kinds: big boxes list them all (-1)."""
    rng = np.random.default_rng(30 + n)
    shapes = [Sphere(rng.uniform(-0.3, 0.3, n), rng.uniform(0.1, 0.4), velocity=rng.uniform(-0.05, 0.05, n))
              for _ in range(CANDIDATES + 2)]
    for _ in range(4):
        c = rng.uniform(-0.4, 0.4, n)
        shapes.append(Box(c - rng.uniform(0.05, 0.3, n), c + rng.uniform(0.05, 0.3, n)))
    lo, hi, t = query_boxes(shapes, n, 150, rng, half=1.0)
    counts, contains = check_cull(shapes, n, lo, hi, t, device, seed=n)
    assert (counts == -1).any() and (counts >= 0).any() and contains.any()


@pytest.mark.parametrize("n", sk.DIMS)
@pytest.mark.parametrize("spheres, boxes", [(CANDIDATES - 1, 0), (CANDIDATES, 0), (CANDIDATES + 1, 0),
                                            (CANDIDATES - 3, 3), (CANDIDATES - 3, 4), (0, CANDIDATES + 1)])
def test_cull_list_full_then_overflow(device, n, spheres, boxes):
    """Shapes that all hold the origin, a small box about it: exactly CANDIDATES fit in the list."""
    shapes = [Sphere([0.01 * j] * n, 0.5) for j in range(spheres)]
    shapes += [Box([-0.5 - 0.01 * j] * n, [0.5] * n) for j in range(boxes)]
    lo = np.full((1, n), -0.05, dtype=np.float32)
    hi = np.full((1, n), 0.05, dtype=np.float32)
    counts, contains = check_cull(shapes, n, lo, hi, np.zeros(1, dtype=np.float32), device)
    total = spheres + boxes
    assert counts[0] == (total if total <= CANDIDATES else -1)
    assert contains.all()


@pytest.mark.parametrize("n", sk.DIMS)
def test_cull_boxes_meeting_nothing(device, n):
    shapes = scene(n)
    rng = np.random.default_rng(40 + n)
    centre = rng.uniform(5.0, 9.0, size=(50, n)) * rng.choice([-1, 1], size=(50, n))
    lo = (centre - 0.5).astype(np.float32)
    hi = (centre + 0.5).astype(np.float32)
    lo[:, 0] = np.abs(lo[:, 0]) + 4.0  # beyond every shape on axis 0, which every shape tests
    hi[:, 0] = lo[:, 0] + 1.0
    counts, contains = check_cull(shapes, n, lo, hi, rng.choice(TIMES, 50).astype(np.float32), device)
    assert np.all(counts == 0) and not contains.any()


@pytest.mark.parametrize("n", sk.DIMS)
def test_cull_at_touching_boxes(device, n):
    """Boxes whose nearest corner is on (or an ulp off) a sphere's surface, or whose face is a box
    shape's face: the float32 edge cases of `meets` against `inside`."""
    shapes = [s for s in scene(n) if getattr(s, "radius", 1.0) > 0]
    los, his, ts = [], [], []
    for s in shapes:
        for t in (0.0, 2.5):
            slo, shi = ref_bounds(s, t)
            for scale in (1.0 - 1e-6, 1.0, 1.0 + 1e-6, 1.0 + 5e-5):
                for sign in (-1.0, 1.0):
                    lo = np.full(n, 0.0)
                    if isinstance(s, Sphere):
                        c = np.array(s.center) + t * np.array(s.velocity)
                        direction = sign * np.ones(s.ndim) / np.sqrt(s.ndim)
                        corner = c + scale * s.radius * direction
                        lo[: s.ndim] = np.minimum(corner, corner + 0.3 * direction)
                        hi = lo.copy()
                        hi[: s.ndim] = np.maximum(corner, corner + 0.3 * direction)
                    else:
                        face = slo[0] - (scale - 1.0) if sign < 0 else shi[0] + (scale - 1.0)
                        lo[: s.ndim] = (slo + shi) / 2
                        hi = lo + 0.1
                        lo[0], hi[0] = (face - 0.2, face) if sign < 0 else (face, face + 0.2)
                    los.append(lo)
                    his.append(hi)
                    ts.append(t)
    lo, hi = np.array(los, dtype=np.float32), np.array(his, dtype=np.float32)
    check_cull(shapes, n, lo, hi, np.array(ts, dtype=np.float32), device, per_box=4)


# == 5. the registry ============================================================================


def test_registry_kinds():
    assert Sphere in SHAPES and Box in SHAPES
    kinds = [s.kind for s in SHAPES]
    plurals = [s.plural for s in SHAPES]
    assert len(set(kinds)) == len(kinds) and len(set(plurals)) == len(plurals)
    assert all(kinds) and all(plurals) and not set(kinds) & set(plurals)
    for shape in SHAPES:
        assert issubclass(shape, Shape) and shape_kind(shape.kind) is shape
        assert shape.position_key in shape.__dataclass_fields__
    with pytest.raises(KeyError):
        shape_kind("teapot")


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_row_width_matches_pack(n):
    for shape in dyadic_shapes(n):
        assert shape.pack(n).shape == (type(shape).row_width(n),)
    for kind in SHAPES:
        assert Region().table(kind, n).shape == (0, kind.row_width(n))


@pytest.mark.parametrize("n", [2, 3])
def test_region_groups_shapes_by_kind(device, n):
    shapes = [s for s in dyadic_shapes(n) if s.ndim <= n]
    mixed = shapes[::-1]
    rng = np.random.default_rng(9)
    rng.shuffle(mixed)
    region = Region(shapes=mixed)
    expected = [s for kind in SHAPES for s in mixed if type(s) is kind]
    assert list(region.shapes) == expected
    assert Region(spheres=region.spheres, boxes=region.boxes) == region
    assert Region(boxes=region.boxes, shapes=region.spheres) == region
    table, starts = region.packed(n)
    width = max(kind.row_width(n) for kind in SHAPES)
    assert table.dtype == np.float32 and table.shape == (len(expected), width)
    counts = [sum(type(s) is kind for s in mixed) for kind in SHAPES]
    assert starts == [0, *np.cumsum(counts).tolist()]
    for j, kind in enumerate(SHAPES):
        np.testing.assert_array_equal(region.table(kind, n), table[starts[j]: starts[j + 1], : kind.row_width(n)])
        for r in range(starts[j], starts[j + 1]):
            assert type(region.shapes[r]) is kind
            np.testing.assert_array_equal(table[r, : kind.row_width(n)], expected_row(region.shapes[r], n))
            np.testing.assert_array_equal(table[r, kind.row_width(n):], 0.0)
            assert kind.from_row(table[r, : kind.row_width(n)], n) == region.shapes[r]
    args = region_args(region, n, device)
    np.testing.assert_array_equal(args.rows.numpy(), table)
    assert len(starts) == starts_type()._length_ and list(args.starts) == starts
    empty_table, empty_starts = Region().packed(n)
    assert empty_table.shape == (0, width) and empty_starts == [0] * (len(SHAPES) + 1)
    assert candidate_type()._length_ == CANDIDATES + 2


def test_region_rejects_other_things():
    with pytest.raises(ProblemError) as err:
        Region(shapes=[Sphere([0.0], 1.0), (0.0, 1.0)])
    assert err.value.key == "region"
    with pytest.raises(ProblemError) as err:
        Region(boxes=[Box([0.0], [1.0])], spheres=[Sphere([0.0, 0.0, 0.0], 1.0)]).check_dim(2, "obstacles")
    assert err.value.key == "obstacles.spheres[0].center"


def test_result_tables_have_one_key_per_region_and_kind():
    obstacles = Region(shapes=[Box([0.5], [0.75]), Sphere([-0.5, 0.25], 0.25), Sphere([0.0], 0.125)])
    target = Region(boxes=[Box([0.75, 0.75], [1.0, 1.0])])
    keep_in = Region(spheres=[Sphere([0.0, 0.0], 0.875)])
    problem = gbe.Problem(grid=gbe.Grid([-1, -1], [1, 1], [5, 5]), inputs=gbe.input_grid([-1, -1], [1, 1], [3, 3]),
                          dynamics=dyn.linear(np.eye(2), 0.1 * np.eye(2)), objective=obj.min_time(), horizon=3,
                          obstacles=obstacles, target=target, keep_in=keep_in)
    tables = region_tables(problem)
    expected = {f"{prefix}_{kind.plural}" for prefix in ("obstacle", "target", "keep_in") for kind in SHAPES}
    assert set(tables) == expected and len(tables) == 3 * len(SHAPES)
    assert {"obstacle_spheres", "obstacle_boxes", "target_boxes", "keep_in_spheres"} <= expected
    for prefix, region in (("obstacle", obstacles), ("target", target), ("keep_in", keep_in)):
        for kind in SHAPES:
            table = tables[f"{prefix}_{kind.plural}"]
            shapes = region.of_kind(kind)
            assert table.shape == (len(shapes), kind.row_width(2))
            assert tuple(kind.from_row(row, 2) for row in table) == shapes
