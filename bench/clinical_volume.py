#!/usr/bin/env python3
"""Makes the clinical-size CT of bench/clinical.sh (never committed): the
CT head (../shared/data/cthead_256x256x113_uint16.raw) upsampled linearly
by 2 along each axis (511 x 511 x 225: the old voxels kept, each new one
the mean of its two, four or eight neighbours, rounded to nearest even),
minus 1024 (HU-like values), little-endian int16.

    python3 bench/clinical_volume.py SHARED OUT.raw     (needs numpy)
"""

import sys

import numpy as np


def up(a, axis):
    """Doubles `a` along `axis` less one: a[i] at 2i, (a[i] + a[i+1]) / 2 at 2i + 1."""
    n = a.shape[axis]
    shape = list(a.shape)
    shape[axis] = 2 * n - 1
    out = np.empty(shape, a.dtype)
    even = [slice(None)] * a.ndim
    odd = [slice(None)] * a.ndim
    even[axis] = slice(0, None, 2)
    odd[axis] = slice(1, None, 2)
    lo = [slice(None)] * a.ndim
    hi = [slice(None)] * a.ndim
    lo[axis] = slice(0, n - 1)
    hi[axis] = slice(1, n)
    out[tuple(even)] = a
    out[tuple(odd)] = (a[tuple(lo)] + a[tuple(hi)]) / 2
    return out


def main():
    shared, out = sys.argv[1], sys.argv[2]
    v = np.fromfile(f"{shared}/data/cthead_256x256x113_uint16.raw", dtype="<u2").reshape(113, 256, 256)
    a = v.astype(np.float64)
    for axis in range(3):
        a = up(a, axis)
    hu = np.rint(a) - 1024
    hu.astype("<i2").tofile(out)
    print(f"clinical_volume.py: {out}: {hu.shape[2]}x{hu.shape[1]}x{hu.shape[0]} int16, "
          f"{hu.min():.0f}..{hu.max():.0f}", file=sys.stderr)


if __name__ == "__main__":
    main()
