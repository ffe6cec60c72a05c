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

import math

import numba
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
    flat = np.ascontiguousarray(x).reshape(-1)
    out = np.empty_like(flat)
    s = float(10**digits)
    # (compiled: the mission loop rounds a few dozen values at a time, where numpy's
    # per-operation overhead was most of the cost)
    if _round_into(flat, s, out):
        for k in np.flatnonzero(~(np.abs(flat) < 2.0**51 / s)):
            out[k] = round(float(flat[k]), digits)
    return out.reshape(x.shape)


@numba.njit(cache=True)
def _round_into(x, s, out):
    """``out[k]`` = ``x[k]`` (1-D) rounded to the decimals of scale ``s`` = 10**digits, by
    the method of the module docstring; returns whether some element is left to Python's
    ``round`` (not finite, or ``|x| * s`` at least 2**51: its ``out`` is a placeholder)."""
    lim = 2.0**51 / s
    odd = False
    for k in range(x.shape[0]):
        v = x[k]
        if not abs(v) < lim:  # (NaN and inf too)
            out[k] = v
            odd = True
            continue
        q = v * s
        c = _SPLIT * v
        hi = c - (c - v)
        lo = v - hi
        err = (hi * s - q) + lo * s  # exactly v * s - q
        fq = math.floor(q)
        n = np.rint(q)  # ties to even, right unless q is itself a half-integer
        twice = 2.0 * q  # (exact; q - floor(q) is not, for |q| < 1)
        if math.floor(twice) == twice and fq != q:
            if err > 0.0:
                n = fq + 1.0
            elif err < 0.0:
                n = fq
        out[k] = math.copysign(0.0, v) if n == 0.0 else n / s
    return odd
