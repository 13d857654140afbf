"""Ground alignment: put a clip's contacts back on the ground before training, taking out a floating or sunken root.

A video estimator's ground plane is often a few cm off (the whole body floats above the floor or sinks into it), and
it can wander slowly over a take. A simulated character can do neither; tracking a reference that does pulls its
root up or down, and it bends or stretches its legs to follow (the suite's inputs sunk by 3.5 cm came out with shins
and feet 6-12 cm off in root-relative MPJPE). Per frame, the clip's ground level is read as a low percentile of the
body's lowest point over a window around the frame (the contacts in it: the feet in a walk, the hands and back in a
get-up, the landings around a jump's flight), low-passed, and taken off the root height. Poses and horizontal paths
are left as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..clip import Clip
from ..curves import lowpass_frames


@dataclass(frozen=True)
class GroundAlignCfg:
    """How the clip's ground level is read."""

    window_s: float = 2.0
    """Frames within half of this of a frame are read for its ground level, s: long enough to hold a landing on
    either side of a jump's flight, short enough to follow a ground plane that wanders."""
    percentile: float = 10.0
    """The ground level: this percentile of the body's lowest point over the window, % (low, not the minimum, so a
    single jittered frame does not set it)."""
    smooth_s: float = 1.0
    """Full width at half maximum of the Gaussian low-pass on the ground level, s (a misestimated ground is slow)."""


def ground_level(lowest_m: np.ndarray, fps: float, cfg: GroundAlignCfg = GroundAlignCfg()) -> np.ndarray:
    """The clip's ground level [T] (m; positive: floating, negative: sunk) from the body's lowest point per frame
    [T] (the analysis' `lowest_point_m` of one character)."""
    lowest = np.asarray(lowest_m, dtype=np.float64)
    if lowest.ndim != 1 or lowest.size == 0:
        raise ValueError(f"lowest_m must be a non-empty [T] series, got shape {lowest.shape}")
    half = max(int(round(0.5 * cfg.window_s * fps)), 0)
    t = lowest.size
    level = np.array([np.percentile(lowest[max(i - half, 0):min(i + half + 1, t)], cfg.percentile)
                      for i in range(t)])
    return lowpass_frames(level, fps, cfg.smooth_s) if cfg.smooth_s > 0 else level


def align_ground(clip: Clip, lowest_m: np.ndarray, cfg: GroundAlignCfg = GroundAlignCfg()) -> tuple[Clip, dict]:
    """A copy of `clip` with each character's root lowered by its ground level (see the module), from the lowest
    point per frame and character [T, C] (the analysis' `lowest_point_m` of this clip); the summary says by how
    much (m, positive: lowered)."""
    lowest = np.asarray(lowest_m, dtype=np.float64)
    if lowest.shape != (clip.frames, len(clip.characters)):
        raise ValueError(f"lowest_m must be [{clip.frames}, {len(clip.characters)}], got {lowest.shape}")
    out = clip.copy()
    summary = {"offset_mean_m": [], "offset_max_abs_m": []}
    for c, m in enumerate(out.characters):
        level = ground_level(lowest[:, c], float(clip.fps), cfg)
        m.root_pos_w[:, 2] -= level
        summary["offset_mean_m"].append(round(float(level.mean()), 6))
        summary["offset_max_abs_m"].append(round(float(np.abs(level).max()), 6))
    return out, summary
