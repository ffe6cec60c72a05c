"""The mission's compiled attitudes equal the numpy frame conversions they replace."""

from __future__ import annotations

import numpy as np

from counter_cli import frames
from counter_cli.mission.pose import attitudes


def test_attitudes_equal_the_frames_conversions():
    rng = np.random.default_rng(4)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[0] = [1.0, 0.0, 0.0, 0.0]  # body FRD aligned with ENU axes
    y = np.zeros((500, 13))
    y[:, 6:10] = q
    q_ned, euler = attitudes(y)
    want_q = frames.quat_ned_from_frd(q)
    yaw, pitch, roll = frames.euler321_from_quat(want_q)
    np.testing.assert_allclose(q_ned, want_q, atol=1e-15)
    np.testing.assert_allclose(euler[:, 0], np.degrees(roll), atol=1e-12)
    np.testing.assert_allclose(euler[:, 1], np.degrees(pitch), atol=1e-12)
    heading = frames.wrap_deg_360(np.degrees(yaw))
    d = np.abs(euler[:, 2] - heading)
    assert np.all(np.minimum(d, 360.0 - d) < 1e-12)
    assert np.all((euler[:, 2] >= 0.0) & (euler[:, 2] < 360.0))


def test_level_flight_north_and_east_headings():
    # States built from known NED Euler angles through the frames module.
    for heading_deg in (0.0, 90.0, 225.0):
        q_ned = frames.quat_from_euler321(np.radians(heading_deg), 0.1, -0.2)
        y = np.zeros((1, 13))
        y[0, 6:10] = frames.quat_enu_from_frd(q_ned)
        _q, e = attitudes(y)
        np.testing.assert_allclose(e[0], [np.degrees(-0.2), np.degrees(0.1), heading_deg],
                                   atol=1e-9)
