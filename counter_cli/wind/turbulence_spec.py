"""Which Dryden turbulence (counter_cli.wind.dryden): the low-altitude intensity W20, by name
(MIL-F-8785C's light, moderate, severe) or as W20 or sigma_w, parsed from a mission's
``[wind] turbulence`` or ``vehicle fly --turbulence``. Apart from the model so that parsing
needs no numba."""

from __future__ import annotations

import math
from dataclasses import dataclass

KNOT_M_S = 1852.0 / 3600.0
# The low-altitude intensity parameter W20 by name (MIL-F-8785C fig. 11, MIL-HDBK-1797
# fig. 261): the 20 ft wind of light, moderate and severe turbulence, knots.
INTENSITY_W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}


@dataclass(frozen=True)
class TurbulenceSpec:
    """Which Dryden turbulence: the low-altitude intensity parameter ``w20_mps`` (the mean
    wind at 20 ft, 6.1 m) and how it was given (``source``: ``"moderate"``, ``"w20 8 m/s"``,
    ``"sigma_w 1.5 m/s"``). ``sigma_w_mps = 0.1 W20``; the horizontal intensities follow from
    the altitude (:func:`counter_cli.wind.dryden.scales`)."""

    w20_mps: float
    source: str

    @property
    def sigma_w_mps(self) -> float:
        return 0.1 * self.w20_mps

    def params(self) -> dict[str, float | str]:
        """JSON-ready: the source, W20 and sigma_w (m/s)."""
        return {"source": self.source, "w20_m_s": self.w20_mps, "sigma_w_m_s": self.sigma_w_mps}


def turbulence_spec(intensity: str | None = None, w20_mps: float | None = None,
                    sigma_w_mps: float | None = None) -> TurbulenceSpec | None:
    """The spec from exactly one of: an intensity name (``none`` gives None: no turbulence,
    ``light``, ``moderate``, ``severe``: W20 = 15, 30, 45 kt), ``w20_mps`` (m/s, >= 0) or
    ``sigma_w_mps`` (the vertical intensity, m/s, >= 0; W20 = 10 sigma_w). Raises ValueError
    with a one-line reason."""
    given = [k for k, v in (("intensity", intensity), ("w20", w20_mps),
                            ("sigma_w", sigma_w_mps)) if v is not None]
    if len(given) != 1:
        raise ValueError("give exactly one of intensity, w20 and sigma_w"
                         + (f" (found {', '.join(given)})" if given else ""))
    if intensity is not None:
        if intensity == "none":
            return None
        if intensity not in INTENSITY_W20_KT:
            raise ValueError(f"intensity must be one of none, {', '.join(INTENSITY_W20_KT)}, "
                             f"found {intensity!r}")
        return TurbulenceSpec(INTENSITY_W20_KT[intensity] * KNOT_M_S, intensity)
    name, value = ("w20", w20_mps) if w20_mps is not None else ("sigma_w", sigma_w_mps)
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number of m/s >= 0, found {value!r}")
    w20 = float(value) if name == "w20" else 10.0 * float(value)
    return TurbulenceSpec(w20, f"{name} {float(value):g} m/s")


def parse_turbulence(text: str) -> TurbulenceSpec | None:
    """``--turbulence`` text: ``none``, ``light``, ``moderate``, ``severe``, ``w20=M_S`` or
    ``sigma_w=M_S`` (ValueError with a one-line reason otherwise)."""
    text = text.strip()
    key, eq, value = text.partition("=")
    if not eq:
        return turbulence_spec(intensity=text)
    key = key.strip()
    if key not in ("w20", "sigma_w"):
        raise ValueError(f"expected none, light, moderate, severe, w20=M_S or sigma_w=M_S, "
                         f"found {text!r}")
    try:
        number = float(value)
    except ValueError:
        raise ValueError(f"{key} must be a number of m/s, found {value.strip()!r}") from None
    if key == "w20":
        return turbulence_spec(w20_mps=number)
    return turbulence_spec(sigma_w_mps=number)
