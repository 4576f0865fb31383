"""PFM images and the relMSE of src/render/error_metrics.cpp, for the Python benchmark scripts
(perf/cycles_cbspheres.py inside Blender, perf/cycles_compare.py outside)."""
import sys

import numpy as np


def read_pfm(path):
    """An RGB PFM as float64 rows, bottom row first (as stored)."""
    with open(path, "rb") as f:
        if f.readline().strip() != b"PF":
            sys.exit(f"{path}: not an RGB PFM")
        w, h = (int(v) for v in f.readline().split())
        scale = float(f.readline())
        a = np.frombuffer(f.read(w * h * 12), dtype="<f4" if scale < 0 else ">f4").reshape(h, w, 3)
    return a.astype(np.float64)


def write_pfm(path, a):
    h, w, _ = a.shape
    with open(path, "wb") as f:
        f.write(b"PF\n%d %d\n-1.0\n" % (w, h))
        f.write(np.ascontiguousarray(a, dtype="<f4").tobytes())


def relmse(x, r):
    """Mean over pixels and channels of (x - r)^2 / (r^2 + 0.01)."""
    return float(np.mean((x - r) ** 2 / (r * r + 0.01)))
