"""Foot lock: where the reference has a foot planted, its contact point held still, before training.

A capture's planted feet slide on their own as well as with a drifting root (`edit.stance_hold` takes out the part
all planted feet share): the estimator's foot wanders by a few centimetres within a stance. A simulated foot on the
ground cannot follow that without lifting, so a character tracking such a reference shuffles, the planted foot
popping up and across. With the lock, each stance's contact point (the slowest of the foot's corners that touch the
ground, as the stance hold reads it: the heel at heel strike, the toe at toe-off) stays where it is at mid-stance,
by two-bone leg IK (`edit.leg_ik`: the hip in place, the foot's orientation kept); between stances the offset goes
over from one stance's to the next's by a smoothstep over the swing. Heights, the root and the upper body are left
as they are; where the leg cannot reach, the IK stops at its full length and says by how much.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import quat
from ..clip import Clip
from ..curves import smoothstep
from .leg_ik import leg_ik
from .stance_hold import StanceHoldCfg, contact_readings


@dataclass(frozen=True)
class FootLockCfg:
    contact: StanceHoldCfg = field(default_factory=StanceHoldCfg)
    """How stances are found: the stance hold's reading of contact (its contact height, ground level, shortest
    stance and the low-passes on the feet)."""
    stance_trim: float = 0.2
    """Fraction of each stance left out at either end (the foot still landing or already leaving, within the
    contact height but moving as it should); the offset blends in and out over those frames."""


def stance_offsets(runs: list[tuple[int, int]], slip_velocity: np.ndarray, fps: float) -> np.ndarray:
    """Horizontal foot offset [T, 2] (m) that holds each stance's contact point where it is at mid-stance, from the
    runs [start, end) and the contact point's velocity [T, 2]: within a stance minus its slip integrated and centred
    on the stance, across a swing a smoothstep from one stance's last offset to the next's first, held before the
    first stance and after the last."""
    t = slip_velocity.shape[0]
    off = np.zeros((t, 2))
    if not runs:
        return off
    for s, e in runs:
        steps = 0.5 * (slip_velocity[s + 1:e] + slip_velocity[s:e - 1]) / fps
        slid = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])  # how far it slid since the stance began
        off[s:e] = slid.mean(axis=0) - slid
    off[:runs[0][0]] = off[runs[0][0]]
    off[runs[-1][1]:] = off[runs[-1][1] - 1]
    for (_, e0), (s1, _) in zip(runs[:-1], runs[1:]):
        w = smoothstep((np.arange(e0, s1) - (e0 - 1)) / (s1 - (e0 - 1)))
        off[e0:s1] = off[e0 - 1] + w[:, None] * (off[s1] - off[e0 - 1])
    return off


def lock_feet(clip: Clip, cfg: FootLockCfg = FootLockCfg()) -> tuple[Clip, dict]:
    """A copy of `clip` with every planted foot's contact point held still (see the module), and per character and
    foot the stances locked, the largest offset (m), the contact point's mean slip speed over the stances before
    (m/s) and the largest IK residual (m)."""
    from ..analysis.artifacts import inner_frames, inner_runs, stance_runs

    out = clip.copy()
    fps = float(clip.fps)
    record = {"characters": []}
    for m in out.characters:
        ch = m.character
        read = contact_readings(m, fps, cfg.contact)
        feet = {}
        if read:
            ground = float(np.percentile(np.stack([h for h, _ in read]), cfg.contact.ground_percentile))
        for name, (height, slip) in zip(ch.foot_bodies, read):
            runs = stance_runs(height - ground, fps, cfg.contact.contact_height_m, cfg.contact.min_stance_s)
            runs = [(s, e) for s, e in inner_runs(runs, cfg.stance_trim) if e - s >= 2]  # a slip needs two frames
            off = stance_offsets(runs, slip, fps)
            residual = leg_ik(m, ch.body_index(name), np.concatenate([off, np.zeros((m.frames, 1))], axis=1))
            in_stance = inner_frames(runs, m.frames, 0.0)
            feet[name] = {"stances": len(runs), "max_offset_m": round(float(np.linalg.norm(off, axis=1).max()), 5),
                          "slip_m_s": round(float(np.linalg.norm(slip[in_stance], axis=1).mean())
                                            if in_stance.any() else 0.0, 5),
                          "max_ik_residual_m": round(float(residual.max()), 5)}
        m.joint_rot_b[:] = quat.continuous(m.joint_rot_b)
        record["characters"].append({"name": m.name, "feet": feet})
    return out, record
