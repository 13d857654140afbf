"""Where a clip floats: frames on which nothing can hold the character up where the clip has it.

A character whose lowest point is above the ground touches nothing, so its centre of mass must fall at g. Where the
clip's centre of mass does not (a smoothed or offset root: the capture's classic floating), the height of its
lowest point above the ground is how far a simulated character, standing on the ground, must be under it. A real
flight is ballistic and gets nothing, where PhysDiff's floating figure counts it. `analyze` reports it per frame
(`unsupported_height_m`) and as `floating_unsupported_mm`; the tracking env can add it to the relaxed error's slack
beside kappa * rho (`TerminationCfg.float_slack`; not in the paper, which relaxes penetration only).

Plain float64 NumPy on the poses and lowest points the analysis kernels produced; it runs once per clip.
"""

from __future__ import annotations

import numpy as np

from .. import quat

GRAVITY = 9.81


def centre_of_mass(body_pos: np.ndarray, body_rot: np.ndarray, character) -> np.ndarray:
    """World centre of mass [..., 3] from body origins [..., B, 3] and orientations [..., B, 4] (x y z w) of
    `character` (a `warpclean.character.Character`): each body's mass at its shapes' mass-weighted centre."""
    local = np.zeros((character.body_count, 3))
    for i, b in enumerate(character.bodies):
        m = np.array([s.mass for s in b.shapes])
        if m.sum() > 0:
            centres = np.array([np.add(s.p0, s.p1 if s.p1 is not None else s.p0) * 0.5 for s in b.shapes])
            local[i] = (m[:, None] * centres).sum(axis=0) / m.sum()
    masses = character.body_masses
    world = np.asarray(body_pos, np.float64) + quat.rotate(np.asarray(body_rot, np.float64), local)
    return (masses[:, None] * world).sum(axis=-2) / masses.sum()


def _curvature_weights(offsets: np.ndarray, fps: float) -> np.ndarray:
    """Weights w with d2z/dt2 = sum_k w_k z(offset_k) for the least-squares parabola through those frames."""
    s = offsets / fps
    return 2.0 * np.linalg.pinv(np.stack([s**2, s, np.ones_like(s)], axis=1))[0]


def vertical_acceleration(z: np.ndarray, fps: float, window_s: float = 0.07) -> np.ndarray:
    """d2z/dt2 [F] of a height track by a least-squares parabola over +-window_s around each frame (Savitzky-Golay,
    the window clipped at the ends): capture noise doubled-differentiated frame to frame swamps g. Interior frames
    share one set of weights (a correlation over the track); only the few frames near the ends fit their own."""
    z = np.asarray(z, np.float64)
    f = z.shape[0]
    half = max(int(round(window_s * fps)), 1)
    out = np.zeros(f)
    if f < 3:
        return out
    if f > 2 * half:
        out[half:f - half] = np.correlate(z, _curvature_weights(np.arange(-half, half + 1.0), fps), mode="valid")
    for t in [*range(min(half, f)), *range(max(f - half, half), f)]:  # the ends: windows clipped to the track
        lo, hi = max(t - half, 0), min(t + half + 1, f)
        if hi - lo < 3:  # a parabola needs three points
            lo, hi = (0, 3) if lo == 0 else (f - 3, f)
        out[t] = _curvature_weights(np.arange(lo, hi) - float(t), fps) @ z[lo:hi]
    return out


def unsupported_height(lowest_z: np.ndarray, com_z: np.ndarray, fps: float, tolerance_m: float = 0.005,
                       support_fraction: float = 0.5, window_s: float = 0.07) -> np.ndarray:
    """Per frame [F]: how far the clip's lowest point is above the ground (less `tolerance_m`) on frames where the
    centre of mass is held up, i.e. falls at less than (1 - support_fraction) * g; 0 elsewhere (on the ground, or
    in a ballistic flight). lowest_z, com_z: [F] heights, m."""
    lowest_z, com_z = np.asarray(lowest_z, np.float64), np.asarray(com_z, np.float64)
    if lowest_z.shape != com_z.shape or lowest_z.ndim != 1:
        raise ValueError(f"lowest_z {lowest_z.shape} and com_z {com_z.shape} must be the same [F]")
    held_up = vertical_acceleration(com_z, fps, window_s) > -(1.0 - support_fraction) * GRAVITY
    return np.where(held_up, np.maximum(lowest_z - tolerance_m, 0.0), 0.0)
