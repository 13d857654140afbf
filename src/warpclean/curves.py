"""Smooth ramps and low-passes shared by the motions our code authors or alters (the demo clips, the corruptions, loop
blends, the reference passes before training)."""

from __future__ import annotations

import math

import numpy as np


def smoothstep(x: np.ndarray) -> np.ndarray:
    """0 below 0, 1 above 1, 3x^2 - 2x^3 between: a ramp with zero slope at both ends (no velocity jump)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def gaussian_lowpass(x: np.ndarray, sigma_frames: float, keep_trend: bool = False) -> np.ndarray:
    """Gaussian filter of a [T] signal (std in frames), ends mirrored. keep_trend: each end point-reflected about
    the straight line fitted to the kernel's reach there (x[-k] = 2 a - x[k], a the line at the end) instead, so a
    signal that moves at its ends keeps its rate there, its noise low-passed too (a path or a rotation low-passed
    with plain mirrored ends slows to a stop at its first and last frames)."""
    if sigma_frames < 1e-6 or x.size < 2:
        return x.copy()
    r = int(math.ceil(3.0 * sigma_frames))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_frames) ** 2)
    if not keep_trend:
        return np.convolve(np.pad(x, r, mode="symmetric"), k / k.sum(), mode="valid")
    n = min(x.size, 2 * r + 1)
    start = np.polyval(np.polyfit(np.arange(n), x[:n], 1), 0.0)
    end = np.polyval(np.polyfit(np.arange(n), x[-n:], 1), n - 1.0)
    inside = np.pad(x, r, mode="reflect")  # x[k] mirrored about the end sample, to be turned about the line
    inside[:r] = 2.0 * start - inside[:r]
    inside[-r:] = 2.0 * end - inside[-r:]
    return np.convolve(inside, k / k.sum(), mode="valid")


def fwhm_sigma_frames(fwhm_s: float, fps: float) -> float:
    """The std, in frames, of the Gaussian whose full width at half maximum is `fwhm_s` seconds at `fps`."""
    return fwhm_s * fps / (2.0 * math.sqrt(2.0 * math.log(2.0)))


def lowpass_frames(x: np.ndarray, fps: float, fwhm_s: float, keep_trend: bool = False) -> np.ndarray:
    """`gaussian_lowpass` of full width at half maximum `fwhm_s` along the first (frame) axis of `x`, every other
    entry filtered on its own."""
    sigma = fwhm_sigma_frames(fwhm_s, fps)
    flat = x.reshape(x.shape[0], -1)
    return np.stack([gaussian_lowpass(flat[:, k], sigma, keep_trend) for k in range(flat.shape[1])],
                    axis=1).reshape(x.shape)
