"""The runtime wind field: trilinear interpolation, the background blend, the profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from counter_cli.errors import ParameterError
from counter_cli.wind.field import (
    PARALLEL_MIN_POINTS,
    GridWind,
    NoWind,
    UniformWind,
    WindField,
    _grid_kernel,
    _grid_kernel_threaded,
)
from counter_cli.wind.grid import WindGrid, uniform_coords
from counter_cli.wind.profile import BackgroundProfile


def _grid(fn, shape=(7, 6, 5), origin=(-10.0, 5.0, 0.0), spacing=(2.0, 1.5, 1.0), solid=None):
    nx, ny, nz = shape
    x, y, z = (uniform_coords(o, s, n) for o, s, n in zip(origin, spacing, shape, strict=True))
    zz, yy, xx = np.meshgrid(z, y, x, indexing="ij")
    u, v, w = (np.asarray(c, dtype=np.float32) for c in fn(xx, yy, zz))
    if solid is None:
        solid = np.zeros((nz, ny, nx), dtype=np.uint8)
    return WindGrid(x, y, z, u, v, w, solid)


def _linear(xx, yy, zz):
    # coefficients exactly representable in float32 at the nodes used here
    return (1.0 + 0.5 * xx - 0.25 * yy + 0.125 * zz, -2.0 + 0.25 * xx + yy, 0.5 * zz - 0.5 * xx)


def test_protocol_and_trivial_fields():
    pos = np.array([[0.0, 0.0, 10.0], [5.0, -3.0, 100.0]])
    assert isinstance(NoWind(), WindField)
    assert np.array_equal(NoWind()(0.0, pos), np.zeros((2, 3)))
    uw = UniformWind((3.0, -1.0, 0.5))
    assert isinstance(uw, WindField)
    assert np.array_equal(uw(1.0, pos), [[3.0, -1.0, 0.5]] * 2)


def test_exact_at_nodes():
    rng = np.random.default_rng(5)
    g = _grid(lambda xx, yy, zz: [rng.standard_normal(xx.shape) for _ in range(3)])
    zz, yy, xx = np.meshgrid(g.z_m, g.y_m, g.x_m, indexing="ij")
    pos = np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()])
    got = GridWind(g)(0.0, pos)
    want = np.column_stack([g.u.ravel(), g.v.ravel(), g.w.ravel()]).astype(np.float64)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_linear_field_reproduced_everywhere_inside():
    g = _grid(_linear)
    rng = np.random.default_rng(1)
    lo = np.array([g.x_m[0], g.y_m[0], g.z_m[0]])
    hi = np.array([g.x_m[-1], g.y_m[-1], g.z_m[-1]])
    pos = lo + (hi - lo) * rng.random((5000, 3))
    pos[:8] = [[lo[0], lo[1], lo[2]], [hi[0], hi[1], hi[2]], [hi[0], lo[1], lo[2]],
               [lo[0], hi[1], hi[2]], [hi[0], hi[1], lo[2]], [lo[0], lo[1], hi[2]],
               [hi[0], lo[1], hi[2]], [lo[0], hi[1], lo[2]]]
    want = np.column_stack(_linear(pos[:, 0], pos[:, 1], pos[:, 2]))
    np.testing.assert_allclose(GridWind(g)(0.0, pos), want, atol=1e-5)


def test_matches_scipy_regular_grid_interpolator():
    rng = np.random.default_rng(2)
    g = _grid(lambda xx, yy, zz: [rng.standard_normal(xx.shape) for _ in range(3)],
              shape=(30, 25, 20))
    lo = np.array([g.x_m[0], g.y_m[0], g.z_m[0]])
    hi = np.array([g.x_m[-1], g.y_m[-1], g.z_m[-1]])
    pos = lo + (hi - lo) * rng.random((100_000, 3))
    rgi = RegularGridInterpolator((g.z_m, g.y_m, g.x_m), g.velocity_zyx3(), method="linear")
    np.testing.assert_allclose(GridWind(g)(0.0, pos), rgi(pos[:, ::-1]), rtol=0, atol=1e-6)


def test_batch_rows_equal_single_calls():
    rng = np.random.default_rng(3)
    g = _grid(lambda xx, yy, zz: [rng.standard_normal(xx.shape) for _ in range(3)])
    field = GridWind(g, BackgroundProfile("power", 4.0, 10.0, 200.0, 0.25), blend_m=5.0)
    pos = rng.uniform(-30, 30, (50, 3))
    batch = field(0.0, pos)
    singles = np.vstack([field(0.0, p[None]) for p in pos])
    assert np.array_equal(batch, singles)


def test_below_ground_is_still_and_nan_propagates():
    g = _grid(_linear)
    bg = BackgroundProfile("uniform", 5.0)
    field = GridWind(g, bg)
    out = field(0.0, np.array([[0.0, 6.0, -0.01], [500.0, 0.0, -3.0], [np.nan, 6.0, 1.0],
                               [0.0, 6.0, np.nan]]))
    assert np.array_equal(out[:2], np.zeros((2, 3)))
    assert np.isnan(out[2:]).all()


def _mixed_points(rng, n):
    """Points inside the box, outside it (within and beyond the blend), below ground, NaN."""
    pos = rng.uniform([-40.0, -20.0, -5.0], [40.0, 35.0, 30.0], (n, 3))
    pos[::7, 2] = -rng.uniform(0.0, 3.0, len(pos[::7]))  # below ground
    pos[3::11] = rng.uniform([-10.0, 5.0, 0.0], [2.0, 12.5, 4.0], (len(pos[3::11]), 3))
    pos[5::13, 0] = np.nan
    pos[6::17, 2] = np.nan
    return pos


def test_threaded_and_serial_kernels_give_the_same_bits():
    rng = np.random.default_rng(11)
    g = _grid(lambda xx, yy, zz: [rng.standard_normal(xx.shape) for _ in range(3)])
    field = GridWind(g, BackgroundProfile("log", 6.0, 10.0, 250.0, roughness_m=0.3), blend_m=8.0)
    pos = _mixed_points(rng, 5000)
    outs = []
    for kernel in (_grid_kernel, _grid_kernel_threaded):
        out = np.full_like(pos, 123.0)
        kernel(pos, field._vel, field._geom, field._prof, out)
        outs.append(out)
    serial, threaded = outs
    assert np.array_equal(serial, threaded, equal_nan=True)
    nan_in = np.isnan(pos).any(axis=1)
    assert nan_in.any() and np.isnan(threaded[nan_in]).all()
    assert not np.isnan(threaded[~nan_in]).any()
    below = ~nan_in & (pos[:, 2] < 0)
    assert below.any() and np.array_equal(threaded[below], np.zeros((below.sum(), 3)))
    outside = ~nan_in & ~below & ((pos < g.origin_m) | (pos > [g.x_m[-1], g.y_m[-1], 4.0])).any(1)
    assert outside.sum() > 1000  # the blend branch is exercised too


def test_large_calls_use_the_threaded_path_with_the_same_results():
    rng = np.random.default_rng(12)
    g = _grid(lambda xx, yy, zz: [rng.standard_normal(xx.shape) for _ in range(3)])
    field = GridWind(g, BackgroundProfile("power", 4.0, 10.0, 200.0, 0.25), blend_m=5.0)
    pos = _mixed_points(rng, PARALLEL_MIN_POINTS + 1)
    big = field(0.0, pos)  # one call >= PARALLEL_MIN_POINTS: threaded
    chunks = np.vstack([field(0.0, pos[i : i + 100]) for i in range(0, len(pos), 100)])
    assert np.array_equal(big, chunks, equal_nan=True)
    serial_only = GridWind(g, field.background, blend_m=5.0)
    serial_only.parallel_min_points = 10**9
    assert np.array_equal(serial_only(0.0, pos), big, equal_nan=True)
    assert np.array_equal(serial_only.fluid_fraction(pos), field.fluid_fraction(pos),
                          equal_nan=True)
    rgi = RegularGridInterpolator((g.z_m, g.y_m, g.x_m), g.velocity_zyx3(), method="linear")
    inside = rng.uniform(g.origin_m, [g.x_m[-1], g.y_m[-1], g.z_m[-1]], (PARALLEL_MIN_POINTS, 3))
    np.testing.assert_allclose(field(0.0, inside), rgi(inside[:, ::-1]), rtol=0, atol=1e-6)


def test_blend_is_continuous_across_the_boundary_and_reaches_the_background():
    g = _grid(_linear)
    bg = BackgroundProfile("log", 6.0, 10.0, 300.0, roughness_m=0.3)
    blend = 8.0
    field = GridWind(g, bg, blend_m=blend)
    x_hi = g.x_m[-1]
    y_mid, z_mid = 9.0, 2.5
    # Approach the +x face from inside and outside: the values meet.
    eps = 1e-7
    inside = field(0.0, np.array([[x_hi - eps, y_mid, z_mid]]))
    outside = field(0.0, np.array([[x_hi + eps, y_mid, z_mid]]))
    np.testing.assert_allclose(inside, outside, atol=1e-5)
    # Along a line leaving the grid, the field changes smoothly (no jumps) ...
    xs = np.linspace(x_hi - 2, x_hi + blend + 2, 2001)
    line = field(0.0, np.column_stack([xs, np.full_like(xs, y_mid), np.full_like(xs, z_mid)]))
    assert np.abs(np.diff(line, axis=0)).max() < 0.05
    # ... follows the closed form of the blend in between ...
    d = 3.0
    r = d / blend
    s = 3 * r**2 - 2 * r**3
    p = np.array([[x_hi + d, y_mid, z_mid]])
    edge = np.array(_linear(x_hi, y_mid, z_mid))
    np.testing.assert_allclose(field(0.0, p)[0], (1 - s) * edge + s * bg(0.0, p)[0], atol=1e-6)
    # ... and is the background beyond the blend distance.
    far = np.array([[x_hi + blend + 0.5, y_mid, z_mid], [0.0, 6.0, g.z_m[-1] + blend + 1]])
    np.testing.assert_allclose(field(0.0, far), bg(0.0, far), atol=1e-12)


def test_blend_uses_distance_to_the_box_corner():
    g = _grid(_linear)
    field = GridWind(g, BackgroundProfile("uniform", 2.0, from_deg=0.0), blend_m=10.0)
    corner = np.array([g.x_m[-1], g.y_m[-1], g.z_m[-1]])
    p = corner + np.array([3.0, 4.0, 0.0])  # 5 m from the corner node
    s = 3 * 0.5**2 - 2 * 0.5**3
    want = (1 - s) * np.array(_linear(*corner)) + s * np.array([0.0, -2.0, 0.0])
    np.testing.assert_allclose(field(0.0, p[None])[0], want, atol=1e-6)


def test_solid_nodes_are_still_and_fluid_fraction():
    solid = np.zeros((5, 6, 7), dtype=np.uint8)
    solid[:3, 2:4, 3:5] = 1
    g0 = _grid(_linear)
    u, v, w = (np.where(solid == 1, 0, c).astype(np.float32) for c in (g0.u, g0.v, g0.w))
    g = WindGrid(g0.x_m, g0.y_m, g0.z_m, u, v, w, solid)
    field = GridWind(g, BackgroundProfile("uniform", 3.0), blend_m=5.0)
    node = np.array([[g.x_m[3], g.y_m[2], g.z_m[1]]])
    assert np.array_equal(field(0.0, node), np.zeros((1, 3)))
    pts = np.array([node[0], [g.x_m[0], g.y_m[0], 4.0], [g.x_m[-1] + 10, 0.0, 1.0],
                    [0.0, 6.0, -1.0], [(g.x_m[3] + g.x_m[2]) / 2, g.y_m[2], g.z_m[1]]])
    np.testing.assert_allclose(field.fluid_fraction(pts), [0.0, 1.0, 1.0, 0.0, 0.5])


@pytest.mark.parametrize(
    ("profile", "formula"),
    [
        (BackgroundProfile("uniform", 7.0, 10.0, 90.0), lambda z: 7.0 + 0 * z),
        (BackgroundProfile("power", 5.0, 10.0, 90.0, exponent=0.3),
         lambda z: 5.0 * (z / 10.0) ** 0.3),
        (BackgroundProfile("log", 5.0, 20.0, 90.0, roughness_m=0.5),
         lambda z: np.where(z > 0.5, 5.0 * np.log(np.maximum(z, 0.5) / 0.5) / np.log(40.0), 0.0)),
        (BackgroundProfile("linear", 4.0, 10.0, 90.0), lambda z: 4.0 * z / 10.0),
        (BackgroundProfile("linear", 4.0, 10.0, 90.0, shear_per_s=0.1),
         lambda z: np.maximum(0.0, 4.0 + 0.1 * (z - 10.0))),
    ],
)
def test_profiles_match_their_formulas(profile, formula):
    z = np.array([0.0, 0.2, 0.5, 1.0, 3.0, 10.0, 20.0, 55.0, 300.0])
    np.testing.assert_allclose(profile.speed(z), formula(z), rtol=1e-12, atol=1e-12)
    # from 90 deg (east): the wind blows toward the west, -x
    pos = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    vel = profile(0.0, pos)
    np.testing.assert_allclose(vel[:, 0], -formula(z), atol=1e-12)
    assert np.array_equal(vel[:, 1:], np.zeros((len(z), 2)))
    assert np.array_equal(profile(0.0, np.array([[0.0, 0.0, -1.0]])), np.zeros((1, 3)))


@pytest.mark.parametrize(("from_deg", "unit"), [(0, (0, -1)), (90, (-1, 0)), (180, (0, 1)),
                                                 (270, (1, 0)), (45, (-1, -1))])
def test_profile_direction_is_meteorological(from_deg, unit):
    p = BackgroundProfile("uniform", 2.0, from_deg=from_deg)
    want = 2.0 * np.array(unit, dtype=float) / math.hypot(*unit)
    np.testing.assert_allclose(p(0.0, np.array([[0.0, 0.0, 5.0]]))[0, :2], want, atol=1e-12)


def test_bad_profiles_and_grids_are_refused():
    with pytest.raises(ParameterError):
        BackgroundProfile("cubic", 1.0)
    with pytest.raises(ParameterError):
        BackgroundProfile("log", 1.0, 10.0, roughness_m=20.0)
    with pytest.raises(ParameterError):
        BackgroundProfile("power", -1.0)
    g = _grid(_linear, shape=(1, 6, 5))
    with pytest.raises(ValueError, match="2 nodes"):
        GridWind(g)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        GridWind(_grid(_linear))(0.0, np.zeros(3))
