"""Smooth ramps and low-passes shared by the motions our code authors or alters (the demo clips, the corruptions, loop
blends, the reference passes before training)."""

from __future__ import annotations

import math

import numpy as np


def smoothstep(x: np.ndarray) -> np.ndarray:
    """0 below 0, 1 above 1, 3x^2 - 2x^3 between: a ramp with zero slope at both ends (no velocity jump)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def gaussian_lowpass(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian filter of a [T] signal (std in frames), ends mirrored."""
    if sigma_frames < 1e-6 or x.size < 2:
        return x.copy()
    r = int(math.ceil(3.0 * sigma_frames))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_frames) ** 2)
    return np.convolve(np.pad(x, r, mode="symmetric"), k / k.sum(), mode="valid")


def fwhm_sigma_frames(fwhm_s: float, fps: float) -> float:
    """The std, in frames, of the Gaussian whose full width at half maximum is `fwhm_s` seconds at `fps`."""
    return fwhm_s * fps / (2.0 * math.sqrt(2.0 * math.log(2.0)))


def lowpass_frames(x: np.ndarray, fps: float, fwhm_s: float) -> np.ndarray:
    """`gaussian_lowpass` of full width at half maximum `fwhm_s` along the first (frame) axis of `x`, every other
    entry filtered on its own."""
    sigma = fwhm_sigma_frames(fwhm_s, fps)
    flat = x.reshape(x.shape[0], -1)
    return np.stack([gaussian_lowpass(flat[:, k], sigma) for k in range(flat.shape[1])], axis=1).reshape(x.shape)
