#!/usr/bin/env python3
"""Fits the asin series of crates/paintbake/src/arccos.rs and checks the arc cosine
built on it against every float in [-1, 1].

Needs numpy and mpmath (`pip install numpy mpmath`); nothing in the build or the tests
runs it. `python3 scripts/fit_arccos.py` prints the coefficients (paste them into
ASIN_SERIES) and then, after about three minutes, how many of the 2,130,706,434 floats
in [-1, 1] come out other than the double-precision acos rounded to a float.
"""

import numpy as np
import mpmath as mp

DEGREE = 8
NODES = 600


def fit():
    """(asin(sqrt z)/sqrt z - 1)/z on [0, 1/4], least squares on Chebyshev nodes."""
    mp.mp.dps = 40

    def target(z):
        z = mp.mpf(z)
        if z == 0:
            return mp.mpf(1) / 6
        s = mp.sqrt(z)
        return (mp.asin(s) / s - 1) / z

    k = np.arange(NODES)
    zs = 0.125 - 0.125 * np.cos(np.pi * (k + 0.5) / NODES)
    ys = np.array([float(target(z)) for z in zs])
    vandermonde = np.vander(zs, DEGREE + 1, increasing=True)
    coefficients, *_ = np.linalg.lstsq(vandermonde, ys, rcond=None)
    return coefficients


def arccos(x32, c):
    """arccos_lanes of arccos.rs, operation for operation, in numpy."""
    x = x32.astype(np.float64)
    a = np.abs(x)
    near_zero = a <= 0.5
    z = np.where(near_zero, x * x, (1.0 - a) * 0.5)
    t = np.where(near_zero, x, np.sqrt(z))
    series = np.full_like(z, c[-1])
    for coefficient in c[-2::-1]:
        series = series * z + coefficient
    asin = t + t * z * series
    angle = np.where(near_zero, np.pi / 2 - asin, np.where(x > 0, 2.0 * asin, np.pi - 2.0 * asin))
    return angle.astype(np.float32)


def check(c):
    one = int(np.float32(1.0).view(np.uint32))
    differ, worst, count = 0, 0, 0
    for sign in (0, 0x80000000):
        for start in range(0, one + 1, 50_000_000):
            bits = np.arange(start, min(start + 50_000_000, one + 1), dtype=np.uint32)
            x = (bits | np.uint32(sign)).view(np.float32)
            exact = np.arccos(x.astype(np.float64)).astype(np.float32)
            ours = arccos(x, c)
            ulps = np.abs(ours.view(np.int32).astype(np.int64) - exact.view(np.int32).astype(np.int64))
            differ += int(np.count_nonzero(ulps))
            worst = max(worst, int(ulps.max()))
            count += len(x)
    print(f"{count} floats: {differ} differ from the rounded double acos, by at most {worst} ulp")


if __name__ == "__main__":
    coefficients = fit()
    for coefficient in coefficients:
        print(f"    {float(coefficient)!r},")
    check(coefficients)
