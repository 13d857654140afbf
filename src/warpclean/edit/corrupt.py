"""Artifact injection: put known, video-capture-like artifacts into a clean clip and record what was done.

`corrupt_clip(clip, CorruptConfig(...))` returns a new clip (the input is never modified) with, in this order:
1. arm penetration: each arm is swung about its shoulder towards the spine until the arm's shapes penetrate the rest
   of the body by the requested depth, on the frames where that takes at most `arm_max_adduction_rad` ("the arm is
   near the body"), with smoothstep ramps on and off. The depths are those of the analysis' own kernels and pairs.
2. slide: the stance feet (the analysis' stance detection on the clean clip) skate at the requested speed while the
   body moves as captured: root untouched, the leg is re-solved by two-bone IK (hip fixed, foot orientation kept in
   world) so the foot moves horizontally back and forth along the heading (a triangle wave, `slide_span_m` peak to
   peak, centred on mid-stance and moving forwards there: the offset then points back at heel strike and forward at
   toe-off, towards the hip, so the leg stays within reach). Between stances the offset is blended during the swing.
   This is what video capture does: the feet skate, the body does not. Where the leg cannot reach, the foot stops
   short (`max_ik_residual_m` in the record).
3. root drift: the whole body slides at a constant horizontal speed along the character's heading at frame 0 (a
   fixed world direction: a video estimator's root drifting against the ground), so every planted foot skates
   with it, as a capture whose root was over-smoothed or whose depth drifts gives.
4. smooth root: the root height low-passed by a Gaussian whose full width at half maximum is the given time, the
   over-smoothed root of video capture that loses the weight shifts. A Gaussian of FWHM W damps the frequency 1/W
   as much as a moving average of width W (to 3 %), without the moving average's ripple.
5. float: a constant height offset of the root (the whole body floats).
6. sink: the whole body lowered (the feet under the floor: a misestimated ground plane).
7. jitter: Gaussian noise (std in rad, per joint, per frame, seeded) on the actuated joints: a rotation vector with
   that std per axis on spherical joints, an angle about the joint axis on revolute ones (they stay revolute).
8. pops: capture glitches, a lost track: about every `pop_every_s` (seeded frames) the whole body jumps sideways by
   the given distance for one or two frames and back.

`clip.meta["corruptions"]` records the config, the seed, each artifact's parameters and affected frames (as
[start, end) runs) and what the analysis measures before and after. Z up, metres, quaternions x y z w.
"""

# Over 400 lines: one CorruptConfig and the injector of each artifact it names, sharing its forward kinematics
# and stance helpers; one module per artifact would split the config from what reads it.

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass

import numpy as np
import warp as wp

from .. import quat
from ..analysis import artifacts as art
from ..analysis.pops import runs_of
from ..character import REVOLUTE, SPHERICAL
from ..clip import CharacterMotion, Clip
from ..curves import fwhm_sigma_frames, gaussian_lowpass, smoothstep
from ..errors import InputError
from ..kinematics import body_transforms
from .arm_sweep import chain_pairs, first_reach, swung_depths
from .leg_ik import leg_ik

ORDER = ("arm_penetration", "slide", "root_drift", "smooth_root", "float", "sink", "jitter", "pops")
FLAGS = {"arm_penetration_m": "--arm-penetration", "slide_m_s": "--slide", "root_drift_m_s": "--root-drift",
         "smooth_root_s": "--smooth-root",
         "float_m": "--float", "sink_m": "--sink", "jitter_rad": "--jitter", "pop_m": "--pop"}


@dataclass
class CorruptConfig:
    """Which artifacts to inject and how strongly; None turns an artifact off."""

    arm_penetration_m: float | None = None
    """Depth the arms penetrate the body by, m."""
    slide_m_s: float | None = None
    """Horizontal speed of the stance feet, m/s."""
    root_drift_m_s: float | None = None
    """Horizontal speed the whole body drifts at along its heading at frame 0, m/s."""
    smooth_root_s: float | None = None
    """Full width at half maximum of the Gaussian low-pass on the root height, s."""
    float_m: float | None = None
    """Height added to the root, m."""
    sink_m: float | None = None
    """Depth the whole body is lowered by, m."""
    jitter_rad: float | None = None
    """Std of the joint rotation noise, rad."""
    pop_m: float | None = None
    """How far the body jumps sideways in a capture glitch, m."""
    pop_every_s: float = 2.0
    """One glitch per this much of the clip (at least one), each 1 or 2 frames long at a seeded frame, s."""
    seed: int = 0
    """Seed of the random parts: the jitter noise, the glitches' frames, lengths and directions."""
    arm_max_adduction_rad: float = 0.8
    """An arm counts as near the body on frames that reach the depth within this swing, rad (about 46 deg)."""
    arm_search_rad: float = 1.2
    """Largest swing tried when searching the depth, rad."""
    arm_search_steps: int = 49
    """Swing angles tried (evenly spaced from 0), interpolated linearly in between."""
    arm_ramp_s: float = 0.2
    """Ramp time of the swing on and off around the near frames, s."""
    slide_span_m: float = 0.15
    """Peak-to-peak travel of a skating foot, m (keeps long stances within the leg's reach)."""
    device: str | None = None
    """Warp device for forward kinematics and the analysis (None: Warp's default)."""

    def enabled(self) -> list[str]:
        values = (self.arm_penetration_m, self.slide_m_s, self.root_drift_m_s, self.smooth_root_s, self.float_m,
                  self.sink_m, self.jitter_rad, self.pop_m)
        return [name for name, v in zip(ORDER, values) if v is not None]

    def validate(self, source=None) -> "CorruptConfig":
        for name, flag in FLAGS.items():
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(source, f"{flag} must be a finite number >= 0, got {v}")
        if not self.enabled():
            raise InputError(source, "no artifact asked for (give at least one of " + ", ".join(FLAGS.values()) + ")")
        if not (0 < self.arm_max_adduction_rad <= self.arm_search_rad) or self.arm_search_steps < 2:
            raise InputError(source, "arm search settings are inconsistent")
        if not (self.slide_span_m > 0 and self.arm_ramp_s >= 0):
            raise InputError(source, "slide_span_m must be > 0 and arm_ramp_s >= 0")
        if not (math.isfinite(self.pop_every_s) and self.pop_every_s > 0):
            raise InputError(source, f"pop_every_s must be > 0, got {self.pop_every_s}")
        return self


# ------------------------------------------------------------------------------------------------ arm penetration


def _arm_penetration(motion: CharacterMotion, fps: float, cfg: CorruptConfig, device) -> dict:
    ch = motion.character
    record = {"depth_m": cfg.arm_penetration_m, "arms": {}}
    angles = np.linspace(0.0, cfg.arm_search_rad, cfg.arm_search_steps)
    ramp = max(cfg.arm_ramp_s * fps, 1e-9)
    all_frames = np.zeros(motion.frames, bool)
    for hand in ch.hand_bodies:
        side = hand.split("_")[0]
        ua = ch.body_index(f"{side}_upper_arm")
        pos, _ = body_transforms(motion, device)
        # swing axis: the arm (shoulder -> hand) turns towards the closest point of the spine (pelvis -> head)
        shoulder, hand_p = pos[:, ua], pos[:, ch.body_index(hand)]
        p0, p1 = pos[:, 0], pos[:, ch.body_index("head")]
        d = p1 - p0
        s = np.clip(np.sum((hand_p - p0) * d, -1) / np.maximum(np.sum(d * d, -1), 1e-12), 0.0, 1.0)
        closest = p0 + s[:, None] * d
        axis = np.cross(hand_p - shoulder, closest - shoulder)
        norm = np.linalg.norm(axis, axis=-1, keepdims=True)
        axis = np.where(norm > 1e-9, axis / np.maximum(norm, 1e-12), 0.0)
        need = first_reach(swung_depths([motion], chain_pairs([motion], 0, ua, device), axis, angles, device),
                           angles, cfg.arm_penetration_m)
        near = np.nan_to_num(need, nan=np.inf) <= cfg.arm_max_adduction_rad
        if not near.any():
            record["arms"][side] = {"frames": [], "max_swing_rad": 0.0}
            continue
        # weight 1 on near frames, smoothstep down to 0 within the ramp; swing held from the nearest near frame
        idx = np.flatnonzero(near)
        frames = np.arange(motion.frames)
        nearest = idx[np.clip(np.searchsorted(idx, frames), 0, idx.size - 1)]
        prev = idx[np.clip(np.searchsorted(idx, frames) - 1, 0, idx.size - 1)]
        nearest = np.where(np.abs(prev - frames) < np.abs(nearest - frames), prev, nearest)
        weight = 1.0 - smoothstep(np.abs(nearest - frames) / ramp)
        swing = weight * need[nearest]
        rot_w = body_transforms(motion, device)[1]
        turn = quat.from_rotvec(axis * swing[:, None])
        new_w = quat.mul(turn, quat.normalize(rot_w[:, ua]))
        local = quat.mul(quat.conj(quat.normalize(rot_w[:, ch.parents[ua]])), new_w)
        changed = swing > 1e-9
        motion.joint_rot_b[changed, ua] = quat.normalize(local[changed])
        all_frames |= changed
        record["arms"][side] = {"frames": runs_of(changed), "near_frames": runs_of(near),
                                "max_swing_rad": round(float(swing.max()), 6)}
    motion.joint_rot_b[:] = quat.continuous(motion.joint_rot_b)
    record["frames"] = runs_of(all_frames)
    return record


# ------------------------------------------------------------------------------------------------------- slide


def _triangle(x: np.ndarray) -> np.ndarray:
    """Triangle wave of slope 1 through 0 at x = 0, peaks +-1 at x = +-1 (period 4)."""
    return 2.0 / np.pi * np.arcsin(np.sin(np.pi * x / 2.0))


def _foot_offsets(runs: list[tuple[int, int]], heading: np.ndarray, fps: float, speed: float, span: float,
                  frames: int) -> np.ndarray:
    """Horizontal offset [T, 3] of one foot: the skate path in each stance, blended across the swings."""
    off = np.zeros((frames, 3))
    if not runs:
        return off
    amp = 0.5 * span
    for s, e in runs:
        h = heading[s:e].mean(axis=0)
        h = h / max(np.linalg.norm(h), 1e-12)
        tau = (np.arange(s, e) - 0.5 * (s + e - 1)) / fps
        travel = amp * _triangle(speed * tau / amp) if speed > 0 else np.zeros(e - s)
        off[s:e] = travel[:, None] * h  # forwards through mid-stance
    off[:runs[0][0]] = off[runs[0][0]]
    off[runs[-1][1]:] = off[runs[-1][1] - 1]
    for (_, e0), (s1, _) in zip(runs[:-1], runs[1:]):
        a, b = off[e0 - 1].copy(), off[s1].copy()
        w = smoothstep((np.arange(e0, s1) - (e0 - 1)) / (s1 - (e0 - 1)))
        off[e0:s1] = a + w[:, None] * (b - a)
    return off


def _slide(motion: CharacterMotion, foot_runs: dict[str, list], fps: float, cfg: CorruptConfig) -> dict:
    ch = motion.character
    heading = quat.rotate(motion.root_rot_w, np.array([1.0, 0.0, 0.0]))
    heading[:, 2] = 0.0
    record = {"speed_m_s": cfg.slide_m_s, "span_m": cfg.slide_span_m, "feet": {}}
    all_frames = np.zeros(motion.frames, bool)
    for name, runs in foot_runs.items():
        off = _foot_offsets(runs, heading, fps, cfg.slide_m_s, cfg.slide_span_m, motion.frames)
        moved = np.linalg.norm(off, axis=-1) > 1e-9
        residual = leg_ik(motion, ch.body_index(name), off) if moved.any() else np.zeros(motion.frames)
        all_frames |= moved
        record["feet"][name] = {"stances": [list(r) for r in runs], "frames": runs_of(moved),
                                "max_offset_m": round(float(np.linalg.norm(off, axis=-1).max()), 6),
                                "max_ik_residual_m": round(float(residual.max()), 6)}
    motion.joint_rot_b[:] = quat.continuous(motion.joint_rot_b)
    record["frames"] = runs_of(all_frames)
    return record


# -------------------------------------------------------------------------------------- root, float and jitter


def _smooth_root(motion: CharacterMotion, fps: float, seconds: float) -> dict:
    sigma = fwhm_sigma_frames(seconds, fps)
    motion.root_pos_w[:, 2] = gaussian_lowpass(motion.root_pos_w[:, 2], sigma)
    return {"fwhm_s": seconds, "sigma_frames": round(sigma, 6), "frames": [[0, motion.frames]]}


def _root_drift(motion: CharacterMotion, fps: float, speed: float) -> dict:
    forward = quat.rotate(motion.root_rot_w[0], np.array([1.0, 0.0, 0.0]))[:2]  # the character faces +x at rest
    norm = float(np.linalg.norm(forward))
    heading = forward / norm if norm > 1e-6 else np.array([1.0, 0.0])  # lying on its face: any horizontal way
    time = np.arange(motion.frames) / fps
    motion.root_pos_w[:, :2] += speed * time[:, None] * heading
    return {"speed_m_s": speed, "direction_xy": [round(float(x), 6) for x in heading],
            "total_m": round(speed * float(time[-1]), 6), "frames": [[0, motion.frames]]}


def _float(motion: CharacterMotion, height: float) -> dict:
    motion.root_pos_w[:, 2] += height
    return {"height_m": height, "frames": [[0, motion.frames]]}


def _sink(motion: CharacterMotion, depth: float) -> dict:
    motion.root_pos_w[:, 2] -= depth
    return {"depth_m": depth, "frames": [[0, motion.frames]]}


def _pops(motion: CharacterMotion, fps: float, size: float, every_s: float, rng: np.random.Generator) -> dict:
    """One glitch in the middle half of each `every_s` span: the root moved `size` sideways for 1-2 frames."""
    t = motion.frames
    count = max(1, int(t / fps // every_s))
    span = t / count
    runs = []
    for k in range(count):
        start = int(np.clip(round(span * (k + rng.uniform(0.25, 0.75))), 1, t - 3))
        length = int(rng.integers(1, 3))
        heading = rng.uniform(0.0, 2.0 * np.pi)
        motion.root_pos_w[start:start + length, :2] += size * np.array([np.cos(heading), np.sin(heading)])
        runs.append([start, start + length])
    return {"size_m": size, "frames": runs}


def _jitter(motion: CharacterMotion, std: float, rng: np.random.Generator) -> dict:
    ch = motion.character
    noise = rng.normal(0.0, 1.0, (motion.frames, ch.body_count, 3)) * std
    joints = []
    for b, body in enumerate(ch.bodies):
        if body.joint.kind == SPHERICAL:
            delta = quat.from_rotvec(noise[:, b])
        elif body.joint.kind == REVOLUTE:
            delta = quat.from_axis_angle(np.broadcast_to(body.joint.axis, (motion.frames, 3)), noise[:, b, 0])
        else:
            continue
        motion.joint_rot_b[:, b] = quat.normalize(quat.mul(motion.joint_rot_b[:, b], delta))
        joints.append(body.joint.name)
    motion.joint_rot_b[:] = quat.continuous(motion.joint_rot_b)
    return {"std_rad": std, "joints": joints, "frames": [[0, motion.frames]]}


# ------------------------------------------------------------------------------------------------------ the job


def _measure(report, runs_by_char: list[list[list[int]]] | None = None) -> dict:
    s = report.summary
    pen = report.self_penetration_m.max(axis=1)
    out = {"self_penetration_max_m": s.self_penetration_max_m, "foot_skate_m_s": s.foot_skate_m_s,
           "floating_mm": s.floating_mm, "ground_penetration_mm": s.ground_penetration_mm,
           "jitter_m_s2": s.jitter_m_s2, "pop_frames": s.pop_frames,
           "root_height_std_m": float(report.root_height_m.std(axis=0).mean())}
    if runs_by_char is not None:
        mask = np.zeros(report.frames, bool)
        for runs in runs_by_char:
            for s0, e0 in runs:
                mask[s0:e0] = True
        out["self_penetration_mean_on_arm_frames_m"] = float(pen[mask].mean()) if mask.any() else 0.0
    return {k: (None if v is None else round(float(v), 6)) for k, v in out.items()}


def corrupt_clip(clip: Clip, cfg: CorruptConfig) -> Clip:
    """A corrupted copy of `clip` (validated first); `meta["corruptions"]` says what was done and measured."""
    clip.validate()
    cfg.validate(clip.source)
    try:
        device = wp.get_device(cfg.device)
    except Exception as err:  # warp raises RuntimeError/ValueError for unknown or absent devices
        raise InputError(None, f"device {cfg.device!r} is not available ({err})") from None
    out = clip.copy()
    out.meta = copy.deepcopy(clip.meta)
    out.name = f"{clip.name}_corrupt"
    rng = np.random.default_rng(cfg.seed)
    acfg = art.AnalysisConfig()
    before = art.analyze(clip, device, acfg)
    records: dict[str, list] = {name: [] for name in cfg.enabled()}
    for c, motion in enumerate(out.characters):
        fps = float(clip.fps)
        if cfg.arm_penetration_m is not None:
            records["arm_penetration"].append(_arm_penetration(motion, fps, cfg, device))
        if cfg.slide_m_s is not None:
            feet = {}
            for f, (cname, body) in enumerate(before.foot_names):
                if cname == motion.name:
                    feet[body] = art.stance_runs(before.foot_lowest_m[:, f], fps, acfg.stance_height_m,
                                                 acfg.stance_min_s)
            records["slide"].append(_slide(motion, feet, fps, cfg))
        if cfg.root_drift_m_s is not None:
            records["root_drift"].append(_root_drift(motion, fps, cfg.root_drift_m_s))
        if cfg.smooth_root_s is not None:
            records["smooth_root"].append(_smooth_root(motion, fps, cfg.smooth_root_s))
        if cfg.float_m is not None:
            records["float"].append(_float(motion, cfg.float_m))
        if cfg.sink_m is not None:
            records["sink"].append(_sink(motion, cfg.sink_m))
        if cfg.jitter_rad is not None:
            records["jitter"].append(_jitter(motion, cfg.jitter_rad, rng))
        if cfg.pop_m is not None:
            records["pops"].append(_pops(motion, fps, cfg.pop_m, cfg.pop_every_s, rng))
    out.validate()
    after = art.analyze(out, device, acfg)
    arm_runs = [r["frames"] for r in records.get("arm_penetration", [])]
    names = [m.name for m in out.characters]
    record = {
        "seed": cfg.seed, "order": [n for n in ORDER if n in records], "config": asdict(cfg),
        "artifacts": {n: dict(zip(names, recs)) for n, recs in records.items()},
        "measured": {"before": _measure(before, arm_runs), "after": _measure(after, arm_runs)},
    }
    if "corruptions" in clip.meta:
        record["earlier"] = clip.meta["corruptions"]
    out.meta["corruptions"] = record
    return out


def corrupt_file(src, dst, cfg: CorruptConfig, force: bool = False) -> Clip:
    """Load a USD clip, corrupt it and write it atomically (what `warpclean corrupt` does); returns the result."""
    from ..atomic import check_output_path
    from ..io.usd_clip import load_clip, save_clip

    check_output_path(dst, force)
    cfg.validate(src)
    bad = corrupt_clip(load_clip(src), cfg)
    save_clip(bad, dst, force=force)
    return bad
