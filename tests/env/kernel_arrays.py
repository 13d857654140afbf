"""Arrays for kernel tests: float32 / int32 Warp arrays from NumPy, and the float32-rounded inputs in float64 that a
NumPy reference compares against."""

import numpy as np
import warp as wp


def f32(x, dtype=wp.float32, device="cpu"):
    return wp.array(np.asarray(x, np.float32), dtype=dtype, device=device)


def i32(x, device):
    return wp.array(np.asarray(x, np.int32), dtype=wp.int32, device=device)


def as64(x):
    """Float32-rounded inputs, in float64: the reference sees exactly what the kernel reads."""
    return np.asarray(x, np.float32).astype(np.float64)
