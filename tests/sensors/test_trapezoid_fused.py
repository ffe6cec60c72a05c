"""The one-call trapezoid footprint + inside test equals compute_footprint then contains."""

from __future__ import annotations

import numpy as np
import pytest

from counter_cli.sensors.camera import attitude_from_deg
from counter_cli.sensors.footprint import compute_footprint
from counter_cli.sensors.footprint_trapezoid import trapezoid_footprint_and_inside
from counter_cli.sensors.model import Camera, Sensor


@pytest.mark.parametrize("stabilized", [False, True])
def test_fused_call_equals_the_two_steps(stabilized):
    cam = Camera(depression_deg=50.0, half_vertical_deg=20.0, half_horizontal_deg=25.0,
                 azimuth_deg=10.0, mount_offset_m=(0.3, -0.1, 0.05), stabilized=stabilized)
    s = Sensor("t", "trapezoid", cam, max_range_m=400.0, roll_limit_deg=30.0)
    rng = np.random.default_rng(8)
    n = 300
    pos = np.column_stack([rng.uniform(-50, 50, (n, 2)), rng.uniform(-5.0, 150.0, n)])
    q = attitude_from_deg(rng.uniform(-60, 60, n), rng.uniform(-30, 30, n),
                          rng.uniform(0, 360, n))
    pts = rng.uniform(-400, 400, (500, 2))
    fp, inside = trapezoid_footprint_and_inside(s, pos, q, pts)
    want = compute_footprint(s, pos, q)
    assert np.array_equal(fp.on, want.on) and 0 < fp.on.sum() < n  # some off (roll, ground)
    assert np.array_equal(fp.corners_enu_m, want.corners_enu_m)
    assert np.array_equal(fp.hit, want.hit) and np.array_equal(fp.camera_enu_m,
                                                               want.camera_enu_m)
    assert np.array_equal(inside, want.contains(pts)) and inside.any()
