"""Sensors: footprints, urban visibility and identification (paper section V, VI.C).

* :mod:`~counter_cli.sensors.model` the sensor file (``counter.sensor`` TOML) -> :class:`Sensor`;
* :mod:`~counter_cli.sensors.camera` camera rays and their ground points;
* :mod:`~counter_cli.sensors.footprint_ellipse` the fixed ellipse (eq. 1);
* :mod:`~counter_cli.sensors.footprint_trapezoid` the state-dependent trapezoid (eqs. 2-4);
* :mod:`~counter_cli.sensors.footprint_state_ellipse` the state-dependent ellipse (eqs. 5-8);
* :mod:`~counter_cli.sensors.footprint` one entry point and the roll limit;
* :mod:`~counter_cli.sensors.inside` the compiled point-in-footprint kernels;
* :mod:`~counter_cli.sensors.visibility` footprint + road rule + line of sight;
* :mod:`~counter_cli.sensors.los` line of sight through building meshes;
* :mod:`~counter_cli.sensors.team` a whole team's sensing in one compiled call (the mission);
* :mod:`~counter_cli.sensors.atr` MultiUAV2's ATR template and decision rules;
* :mod:`~counter_cli.sensors.resolution` cycles on target, Johnson thresholds.

docs/sensors.md describes every model and parameter.
"""

from counter_cli.sensors.footprint import compute_footprint, sensor_on
from counter_cli.sensors.model import Sensor, load_sensor, parse_sensor

__all__ = ["Sensor", "compute_footprint", "load_sensor", "parse_sensor", "sensor_on"]
