"""The bundled demo clip: a step-and-reach that our own code keyframes, with capture artifacts put in on purpose.

The clean motion: stand, step forward with the right foot, shift the weight between the feet, reach across the
chest with the right hand, return. Legs come from analytic two-bone IK so that the clean feet stay planted.
The artifacts, recorded in `clip.meta["artifacts"]` with their frames:
- the right hand is driven into the chest during the reach (self-penetration),
- the whole body floats (root raised, both feet off the ground) during the step (0.3 s to 1.7 s),
- the planted left foot slides backwards while the weight is on it (1.8 s to 2.8 s, up to 0.37 m/s).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .. import quat
from ..character import HUMANOID
from ..clip import CharacterMotion, Clip
from ..curves import smoothstep

THIGH = 0.421546  # hip -> knee, m (HUMANOID right_shin offset)
SHIN = 0.409870  # knee -> ankle, m
ANKLE_HEIGHT = 0.05  # ankle above the sole of the foot box, m
STAND_HEIGHT = THIGH + SHIN + ANKLE_HEIGHT  # pelvis origin height with straight legs, feet flat


@dataclass
class DemoConfig:
    fps: float = 30.0
    """Frames per second of the authored clip."""
    seconds: float = 4.0
    """Length of the clip, s."""
    float_height: float = 0.05
    """Height the whole body floats by in the middle of the clip, m (0 turns the artifact off)."""
    slide_distance: float = 0.25
    """How far the planted left foot slides backwards during the weight shift, m (0 turns it off)."""
    arm_into_chest: bool = True
    """Drive the reaching hand into the chest (False keeps it in front of the chest)."""


@dataclass
class CleanDemoConfig(DemoConfig):
    """The same step and reach without the artifacts: no float, no slide, the hand in front of the chest (the demo
    as keyframed, what a cleanup of the demo is measured against)."""

    float_height: float = 0.0
    slide_distance: float = 0.0
    arm_into_chest: bool = False


def keyed(t: np.ndarray, keys: list[tuple[float, np.ndarray]]) -> np.ndarray:
    """Piecewise smoothstep interpolation of vector keys [(time, value)], held before the first and after the last."""
    times = np.array([k[0] for k in keys])
    values = np.array([np.asarray(k[1], float) for k in keys])
    out = np.empty((t.shape[0],) + values.shape[1:])
    for i, ti in enumerate(t):
        j = int(np.clip(np.searchsorted(times, ti, side="right") - 1, 0, len(keys) - 1))
        if j == len(keys) - 1:
            out[i] = values[j]
        else:
            w = smoothstep((ti - times[j]) / (times[j + 1] - times[j]))
            out[i] = (1.0 - w) * values[j] + w * values[j + 1]
    return out


def leg_ik(hip_w: np.ndarray, ankle_w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hip, knee, ankle local rotations [T, 4] that put the ankle at `ankle_w` with the foot flat.

    The pelvis is upright and faces +X (the demo never turns). Hip = Rx(roll) Ry(pitch), knee = Ry(bend), ankle =
    the inverse of both so the sole stays level.
    """
    v = ankle_w - hip_w
    d = np.minimum(np.linalg.norm(v, axis=-1), THIGH + SHIN - 1e-4)
    knee = np.pi - np.arccos(np.clip((THIGH**2 + SHIN**2 - d**2) / (2 * THIGH * SHIN), -1.0, 1.0))
    roll = np.arctan2(v[:, 1], -v[:, 2])
    down = np.hypot(v[:, 1], v[:, 2])
    forward = np.arctan2(v[:, 0], down)
    bend_offset = np.arctan2(SHIN * np.sin(knee), THIGH + SHIN * np.cos(knee))
    pitch = -forward - bend_offset
    hip = quat.from_euler(np.stack([roll, pitch, np.zeros_like(roll)], -1), "xyz")
    knee_q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), knee)
    ankle = quat.conj(quat.mul(hip, knee_q))
    return hip, knee_q, ankle


def make_demo_clip(config: DemoConfig | None = None) -> Clip:
    cfg = config or DemoConfig()
    frames = int(round(cfg.seconds * cfg.fps))
    t = np.arange(frames) / cfg.fps
    ch = HUMANOID
    idx = ch.body_index
    hip_y = ch.offsets[idx("left_thigh"), 1]

    # Feet (ankle points, world) and pelvis: a step forward with the right foot, then a weight shift.
    step = 0.32
    right_foot = keyed(t, [(0.4, [0.0, -hip_y, ANKLE_HEIGHT]), (1.2, [step, -hip_y, ANKLE_HEIGHT])])
    lift = 0.08 * np.sin(np.pi * np.clip((t - 0.4) / 0.8, 0.0, 1.0))
    right_foot[:, 2] += lift
    left_foot = np.tile([0.0, hip_y, ANKLE_HEIGHT], (frames, 1))
    pelvis = keyed(t, [(0.0, [0.0, 0.0, STAND_HEIGHT - 0.03]), (0.4, [0.0, -0.02, STAND_HEIGHT - 0.04]),
                       (1.2, [0.12, 0.0, STAND_HEIGHT - 0.06]), (1.8, [0.2, -0.03, STAND_HEIGHT - 0.05]),
                       (3.0, [0.16, 0.0, STAND_HEIGHT - 0.05]), (3.6, [0.16, 0.0, STAND_HEIGHT - 0.04])])

    # Upper body keys (Euler XYZ, rad, in the joint's local frame).
    arms_down_r, arms_down_l = [1.35, 0.0, 0.15], [-1.35, 0.0, -0.15]
    # Reach poses found by a small IK search: the hand 7 cm inside the chest sphere, or 1.7 cm clear in front.
    reach_sh, reach_el = ([0.033, 0.755, 1.479], 2.316) if cfg.arm_into_chest else ([0.024, 0.404, 1.318], 2.086)
    r_shoulder = keyed(t, [(0.0, arms_down_r), (1.6, arms_down_r), (2.2, reach_sh), (2.9, reach_sh), (3.5, arms_down_r)])
    r_elbow = keyed(t, [(0.0, [0.15]), (1.6, [0.15]), (2.2, [reach_el]), (2.9, [reach_el]), (3.5, [0.15])])
    l_shoulder = keyed(t, [(0.0, arms_down_l), (0.8, [-1.25, 0.0, 0.35]), (1.6, arms_down_l)])
    l_elbow = keyed(t, [(0.0, [-0.15]), (0.8, [-0.4]), (1.6, [-0.15])])
    torso = keyed(t, [(0.0, [0.0, 0.05, 0.0]), (1.6, [0.0, 0.08, 0.0]), (2.2, [0.0, 0.15, 0.25]),
                      (2.9, [0.0, 0.15, 0.25]), (3.5, [0.0, 0.05, 0.0])])
    neck = keyed(t, [(0.0, [0.0, 0.0, 0.0]), (2.2, [0.0, 0.2, -0.2]), (3.5, [0.0, 0.0, 0.0])])

    # Artifacts. Slide: the left foot drifts back while it carries the weight (1.8 s to 2.8 s).
    slide = cfg.slide_distance * smoothstep((t - 1.8) / 1.0)
    left_foot_captured = left_foot - np.stack([slide, 0 * slide, 0 * slide], -1)
    float_offset = cfg.float_height * smoothstep((t - 0.3) / 0.4) * (1.0 - smoothstep((t - 1.3) / 0.4))

    rot = quat.identity((frames, ch.body_count))
    for side, foot, sign in (("right", right_foot, -1.0), ("left", left_foot_captured, 1.0)):
        hip_w = pelvis + np.array([0.0, sign * hip_y, 0.0])
        hip, knee, ankle = leg_ik(hip_w, foot)
        rot[:, idx(f"{side}_thigh")], rot[:, idx(f"{side}_shin")], rot[:, idx(f"{side}_foot")] = hip, knee, ankle
    # The torso leans: counter-rotate nothing below it (legs hang from the pelvis, which stays upright).
    rot[:, idx("torso")] = quat.from_euler(torso, "xyz")
    rot[:, idx("head")] = quat.from_euler(neck, "xyz")
    rot[:, idx("right_upper_arm")] = quat.from_euler(r_shoulder, "xyz")
    rot[:, idx("left_upper_arm")] = quat.from_euler(l_shoulder, "xyz")
    rot[:, idx("right_lower_arm")] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), r_elbow[:, 0])
    rot[:, idx("left_lower_arm")] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), l_elbow[:, 0])

    root_pos = pelvis + np.stack([0 * float_offset, 0 * float_offset, float_offset], -1)
    motion = CharacterMotion("Performer", root_pos, quat.identity((frames,)), quat.continuous(rot))

    def frames_where(mask: np.ndarray) -> list[int]:
        idx_ = np.flatnonzero(mask)
        return [int(idx_[0]), int(idx_[-1])] if idx_.size else []

    artifacts = {
        "arm_into_chest": {"frames": frames_where((t >= 2.0) & (t <= 3.1)) if cfg.arm_into_chest else []},
        "float": {"height_m": cfg.float_height, "frames": frames_where(float_offset > 1e-3)},
        "slide": {"foot": "left_foot", "distance_m": cfg.slide_distance, "frames": frames_where(
            (np.gradient(slide) > 1e-5) if cfg.slide_distance > 0 else np.zeros(frames, bool))},
    }
    return Clip(cfg.fps, [motion], name="demo_step_reach",
                meta={"generator": "warpclean demo", "config": asdict(cfg), "artifacts": artifacts}).validate()
