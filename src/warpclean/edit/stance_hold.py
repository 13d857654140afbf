"""Stance hold: take out of a clip's root the drift that makes its planted feet slide, before training.

A video estimator's root drifts against the ground (depth drift, an over-smoothed root): the whole body slides and
every planted foot skates with it. A simulated character tracking that root must either skate too or shuffle after
it; with the drift taken out of the reference, it can stand on its feet and walk the captured steps.

Where a foot is planted, the point it turns about (the slowest of its box's corners that touch the ground: the heel
at heel strike, the toe at toe-off or in a pivot, any corner while the foot is flat) does not move in a clean
capture, so its horizontal velocity there is the drift. Per frame the drift velocity is the mean of the planted
feet's contact velocities, carried linearly across the frames with no planted foot (a swing, a flight), low-passed
(the drift of a capture is slow; the low-pass also averages out joint jitter; the feet are low-passed a little
before contact is read), and integrated into a horizontal root offset that starts at zero at frame 0. Contact is
read relative to the clip's own ground level (a low percentile of its feet's lowest points), so a floating or sunken
capture has its stances too. Heights, rotations and the pose are left as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..clip import CharacterMotion, Clip
from ..curves import lowpass_frames
from ..kinematics import body_transforms
from .. import quat


@dataclass(frozen=True)
class StanceHoldCfg:
    """How stances are found and how smooth the drift is taken to be."""

    contact_height_m: float = 0.025
    """A foot is planted while its lowest corner is this close to the clip's ground level, m (the analysis' stance
    height)."""
    ground_percentile: float = 5.0
    """The clip's ground level: this percentile of its feet's lowest points over all frames, %."""
    min_stance_s: float = 0.15
    """Shortest run of contact that counts as a stance, s."""
    stance_trim: float = 0.2
    """Fraction of each stance left out at either end (the foot landing and leaving) when reading the drift."""
    smooth_s: float = 0.5
    """Full width at half maximum of the Gaussian low-pass on the drift velocity, s."""
    contact_denoise_s: float = 0.1
    """...of the one on the feet's corners before contact and the turning corner are read (a capture's joint jitter
    breaks its stances into pieces too short to count), s."""
    velocity_denoise_s: float = 0.05
    """...and of the one on the corners the contact velocity is taken from: narrower, as a wider one blurs the
    swing's speed into a run's short stances, and wide enough that jitter carried across the swings does not add
    up (0.05 s moved the suite's jittered inputs closest to their clean paths:
    benchmarks/bench_reference_passes.py), s."""


def foot_corners(motion: CharacterMotion) -> list[np.ndarray]:
    """Per foot body of the character (in `foot_bodies` order), the world positions [T, K, 3] of its shapes' corners
    (`Shape.corners`), from one forward kinematics pass."""
    ch = motion.character
    pos, rot = body_transforms(motion)
    out = []
    for name in ch.foot_bodies:
        foot = ch.body_index(name)
        local = np.concatenate([shape.corners() for b, shape in ch.shapes if b == foot])  # [K, 3]
        out.append(pos[:, foot, None] + quat.rotate(rot[:, foot, None], local[None]))
    return out


def _central_velocity(corners: np.ndarray, fps: float) -> np.ndarray:
    """Horizontal velocity [T, K, 2] of every corner by central differences (one-sided at the ends)."""
    t = corners.shape[0]
    i0, i1 = np.maximum(np.arange(t) - 1, 0), np.minimum(np.arange(t) + 1, t - 1)
    span = np.maximum(i1 - i0, 1) / fps
    return (corners[i1, :, :2] - corners[i0, :, :2]) / span[:, None, None]


def contact_velocity(corners: np.ndarray, fps: float, near_m: float = 0.01, measured: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Lowest corner height [T] and the contact velocity [T, 2]: the horizontal velocity of the slowest of the corners
    within `near_m` of the lowest one (the point the foot turns about: the heel at heel strike, the toe at toe-off or
    in a pivot), each corner followed as the same material point, from foot corners [T, K, 3]. `measured`: other
    positions of the same corners [T, K, 3] to take that corner's velocity from (the feet as captured, where the
    corner is picked on low-passed ones: picking the slowest of noisy velocities would shrink the drift)."""
    t = corners.shape[0]
    height = corners[..., 2].min(axis=1)
    vel = _central_velocity(corners, fps)
    speed = np.linalg.norm(vel, axis=-1)
    speed[corners[..., 2] > height[:, None] + near_m] = np.inf
    pick = speed.argmin(axis=1)
    if measured is not None:
        vel = _central_velocity(measured, fps)
    return height, vel[np.arange(t), pick]


def _stance_mask(height: np.ndarray, ground: float, fps: float, cfg: StanceHoldCfg) -> np.ndarray:
    from ..analysis.artifacts import inner_frames, stance_runs

    runs = stance_runs(height - ground, fps, cfg.contact_height_m, cfg.min_stance_s)
    return inner_frames(runs, height.size, cfg.stance_trim)


def drift_velocity(heights: np.ndarray, velocities: np.ndarray, fps: float, cfg: StanceHoldCfg = StanceHoldCfg()
                   ) -> np.ndarray | None:
    """The drift velocity [T, 2] (m/s) from the feet's contact heights [T, F] and contact velocities [T, F, 2];
    None when no foot is ever planted (nothing to read the drift from)."""
    t, n_feet = heights.shape
    ground = float(np.percentile(heights, cfg.ground_percentile))
    planted = np.stack([_stance_mask(heights[:, f], ground, fps, cfg) for f in range(n_feet)], axis=1)
    count = planted.sum(axis=1)
    known = count > 0
    if not known.any():
        return None
    mean = (velocities * planted[..., None]).sum(axis=1) / np.maximum(count, 1)[:, None]
    frames = np.arange(t)
    drift = np.stack([np.interp(frames, frames[known], mean[known, k]) for k in range(2)], axis=1)
    return lowpass_frames(drift, fps, cfg.smooth_s)


def drift_offsets(clip: Clip, cfg: StanceHoldCfg = StanceHoldCfg()) -> list[np.ndarray | None]:
    """Per character, the root's horizontal drift against its planted feet [T, 2] (m, zero at frame 0; see the
    module), or None where no foot is ever planted."""
    return [None if d is None else d[1] for d in _drifts(clip, cfg)]


def contact_readings(motion: CharacterMotion, fps: float, cfg: StanceHoldCfg = StanceHoldCfg()
                     ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per foot body (in `foot_bodies` order) its lowest corner's height [T] and its contact velocity [T, 2]
    (`contact_velocity`): contact and the turning corner read on the low-passed feet, that corner's velocity on feet
    low-passed less."""
    return [contact_velocity(lowpass_frames(c, fps, cfg.contact_denoise_s), fps,
                             measured=lowpass_frames(c, fps, cfg.velocity_denoise_s)) for c in foot_corners(motion)]


def _drifts(clip: Clip, cfg: StanceHoldCfg) -> list[tuple[np.ndarray, np.ndarray] | None]:
    """Per character (drift velocity [T, 2], its offset [T, 2]), or None where no foot is ever planted."""
    fps = float(clip.fps)
    out = []
    for m in clip.characters:
        hv = contact_readings(m, fps, cfg)
        drift = None if not hv else drift_velocity(np.stack([h for h, _ in hv], axis=1),
                                                  np.stack([v for _, v in hv], axis=1), fps, cfg)
        if drift is None:
            out.append(None)
            continue
        # the offset at frame t: the drift integrated over frames 0..t (trapezoids), zero at frame 0
        steps = 0.5 * (drift[1:] + drift[:-1]) / fps
        out.append((drift, np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])))
    return out


def hold_stance_feet(clip: Clip, cfg: StanceHoldCfg = StanceHoldCfg()) -> tuple[Clip, dict]:
    """A copy of `clip` with each character's root drift taken out (see the module); the summary says how far."""
    out = clip.copy()
    summary = {"offset_max_m": [], "drift_mean_m_s": []}
    for m, found in zip(out.characters, _drifts(clip, cfg)):
        if found is None:
            summary["offset_max_m"].append(0.0)
            summary["drift_mean_m_s"].append(0.0)
            continue
        drift, offset = found
        m.root_pos_w[:, :2] -= offset
        summary["offset_max_m"].append(round(float(np.linalg.norm(offset, axis=1).max()), 6))
        summary["drift_mean_m_s"].append(round(float(np.linalg.norm(drift, axis=1).mean()), 6))
    return out, summary
