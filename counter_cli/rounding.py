"""Python's ``round(x, digits)`` for float arrays, bit for bit.

Python rounds a float to ``digits`` decimals exactly: the binary value's exact decimal
expansion rounded half to even, then the nearest float to that decimal. ``numpy.round`` does
not (it scales, rounds and scales back in floating point, which can land a tie on the wrong
side). Files record rounded values (run logs, message payloads), and the same value must come
out whether one path rounded it with ``round`` or another rounded a whole array here.

With ``s = 10**digits`` the integer wanted is ``n``, the nearest to the exact product
``x * s``, ties to even. The float product ``q = fl(x * s)`` is within half an ulp of it, and
``e = x * s - q`` is computed exactly (Dekker's product: ``x`` split into halves of 26 bits,
whose products with the small integer ``s`` are exact). Half-integers are floats here, so ``q``
and the exact product lie on the same side of every half-integer, except when ``q`` is one:
then the sign of ``e`` decides, and ``e = 0`` is a true tie. The result is ``n / s``, the
nearest float to the decimal (IEEE division is correctly rounded); a zero keeps the sign of
``x``, as Python's does.
"""

from __future__ import annotations

import numpy as np

_SPLIT = 134217729.0  # 2**27 + 1: Veltkamp's splitter for float64


def round_exact(x: np.ndarray, digits: int) -> np.ndarray:
    """``round(v, digits)`` of every element of ``x`` (float64, any shape), bit for bit.

    ``digits`` in 0..6 (``10**digits`` times a 27-bit half of ``x`` must be exact). Elements
    that are not finite, or so large that ``x * 10**digits`` reaches 2**51 (where half-integers
    stop being floats), are rounded by Python's ``round`` itself."""
    if not 0 <= digits <= 6:
        raise ValueError(f"digits must be in 0..6, not {digits}")
    x = np.asarray(x, dtype=np.float64)
    s = float(10**digits)
    with np.errstate(invalid="ignore", over="ignore"):  # (inf and NaN: Python's round below)
        return _round(x, s, digits)


def _round(x: np.ndarray, s: float, digits: int) -> np.ndarray:
    q = x * s
    c = _SPLIT * x
    hi = c - (c - x)
    lo = x - hi
    err = (hi * s - q) + lo * s  # exactly x * s - q
    fq = np.floor(q)
    n = np.rint(q)  # ties to even, right unless q is itself a half-integer
    twice = 2.0 * q  # (exact; q - floor(q) is not, for |q| < 1)
    half = (np.floor(twice) == twice) & (fq != q)
    n = np.where(half & (err > 0.0), fq + 1.0, np.where(half & (err < 0.0), fq, n))
    out = np.where(n == 0.0, np.copysign(0.0, x), n / s)
    odd = ~(np.abs(x) < 2.0**51 / s)  # (NaN and inf too)
    if odd.any():
        flat = out.reshape(-1)
        for k in np.flatnonzero(odd.reshape(-1)):
            flat[k] = round(float(x.reshape(-1)[k]), digits)
    return out
