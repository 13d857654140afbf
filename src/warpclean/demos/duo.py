"""The two-character demo clip: two walkers whose paths cross, with inter-character penetration on purpose.

Walker A goes along +X through the origin, walker B along +Y through it, both at a steady walk (legs from
`step_reach.leg_ik`, stance feet planted, pelvis bob and sway, arm swing). B reaches the crossing first, A a moment
later, so at the closest approach their torso spheres' centres are `pass_gap_m` apart: less than the two radii (0.22 m),
so the torsos overlap (A's chest into B's left flank). Before that, A pushes its right arm out at B and the hand goes
`push_depth_m` into B's chest (its torso sphere): an arm two-bone IK aims the hand at a point inside B's chest every
frame of the push. At frame 0 the walkers are well apart (`warpclean.edit.compose.check_characters` accepts it).

Each walker is authored in its own frame (facing +X, pelvis upright) and placed in the world by
`compose.place_motion` (yaw, then offset), so the legs' IK stays in the frame `leg_ik` assumes.
`clip.meta["artifacts"]` records both on purpose penetrations with their frames, computed from the authored poses.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .. import quat
from ..character import HUMANOID
from ..clip import CharacterMotion, Clip
from ..edit.compose import place_motion
from ..curves import smoothstep
from .step_reach import ANKLE_HEIGHT, leg_ik

NAMES = ("WalkerA", "WalkerB")
TORSO_RADIUS = 0.11  # torso sphere, m (HUMANOID torso shape)
HAND_RADIUS = 0.04
TORSO_CENTRE_Z = 0.236151 + 0.12  # torso sphere centre above the pelvis origin, upright, m
UPPER_ARM = 0.274788  # shoulder -> elbow, m
LOWER_ARM = 0.258947  # elbow -> hand centre, m
ARM_HANG = np.array([1.35, 0.0, 0.15])  # right shoulder Euler XYZ with the arm down (demo.py's pose), rad


@dataclass
class DuoConfig:
    fps: float = 30.0
    """Frames per second of the authored clip."""
    seconds: float = 4.0
    """Length of the clip, s."""
    speed_m_s: float = 0.9
    """Walking speed of both walkers, m/s."""
    stride_m: float = 0.9
    """Length of one gait cycle (two steps), m."""
    crossing_s: float = 2.0
    """When walker A's pelvis passes the crossing point (the origin), s."""
    pass_gap_m: float = 0.12
    """Closest distance between the two torso sphere centres, m (< 0.22 m: the torsos overlap)."""
    arm_into_chest: bool = True
    """Walker A pushes its right hand into B's chest before the crossing."""
    push_depth_m: float = 0.06
    """How far A's hand goes into B's torso sphere during the push, m."""
    push_s: tuple[float, float] = (1.4, 1.75)
    """Start and end of the full push, s (the arm blends in and out over 0.2 s either side)."""


@dataclass
class CleanDuoConfig(DuoConfig):
    """The same walk without the artifacts: the walkers pass 0.9 m apart (at 0.6 m their feet still meet) and
    nobody pushes."""

    pass_gap_m: float = 0.9
    arm_into_chest: bool = False


def walk_cycle(t: np.ndarray, cfg: DuoConfig, phase_s: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pelvis, right ankle and left ankle positions [T, 3] of a straight walk along +X in the walker's frame.

    The pelvis moves at cfg.speed_m_s from x = 0 at t = 0; each foot is planted for 60% of the cycle and swings
    (smoothstep forward, 6 cm sine lift) for the rest; the right foot lands at t = phase_s (mod the cycle).
    """
    v, stride = cfg.speed_m_s, cfg.stride_m
    period = stride / v
    hip_y = abs(HUMANOID.offsets[HUMANOID.body_index("left_thigh"), 1])
    reach = 0.3 * stride  # foot ahead of the pelvis when it lands (half the 60% stance travel)
    feet = []
    for side, (sign, land) in enumerate(((-1.0, phase_s), (1.0, phase_s + 0.5 * period))):
        u = (t - land) / period
        k = np.floor(u)
        f = u - k
        x_plant = v * (land + k * period) + reach
        swing = np.clip((f - 0.6) / 0.4, 0.0, 1.0)
        x = x_plant + smoothstep(swing) * stride
        z = ANKLE_HEIGHT + 0.06 * np.sin(np.pi * swing)
        feet.append(np.stack([x, np.full_like(t, sign * hip_y), z], -1))
    u = (t - phase_s) / period
    pelvis = np.stack([v * t, 0.02 * np.sin(2 * np.pi * u - 0.5 * np.pi), 0.80 + 0.012 * np.cos(4 * np.pi * u)], -1)
    return pelvis, feet[0], feet[1]


def arm_ik(shoulder: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Right shoulder and elbow rotations [T, 4] that put the hand centre at `target` (the torso's frame, upright:
    rotations relative to the torso). The elbow bends in the plane the straight arm would swing in."""
    d = target - shoulder
    length = np.clip(np.linalg.norm(d, axis=-1), 0.05, UPPER_ARM + LOWER_ARM - 1e-4)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    cos_in = (UPPER_ARM**2 + LOWER_ARM**2 - length**2) / (2 * UPPER_ARM * LOWER_ARM)
    bend = np.pi - np.arccos(np.clip(cos_in, -1.0, 1.0))  # right elbow: + about Z bends the forearm forward
    beta = np.arctan2(LOWER_ARM * np.sin(bend), UPPER_ARM + LOWER_ARM * np.cos(bend))  # hand off the upper arm
    # Euler XYZ [0, b, c] maps the T-pose arm (0, -1, 0) to (sin c cos b, -cos c, -sin c sin b) = d
    c = np.arccos(np.clip(-d[:, 1], -1.0, 1.0))
    b = np.arctan2(-d[:, 2], d[:, 0])
    shoulder_q = quat.from_euler(np.stack([np.zeros_like(b), b, c - beta], -1), "xyz")
    return shoulder_q, quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), bend)


def _walker(t: np.ndarray, cfg: DuoConfig, phase_s: float, name: str) -> tuple[CharacterMotion, np.ndarray]:
    """A walker in its own frame, and its pelvis path [T, 3]."""
    ch = HUMANOID
    idx = ch.body_index
    pelvis, right, left = walk_cycle(t, cfg, phase_s)
    hip_y = abs(ch.offsets[idx("left_thigh"), 1])
    rot = quat.identity((t.size, ch.body_count))
    for side, foot, sign in (("right", right, -1.0), ("left", left, 1.0)):
        hip, knee, ankle = leg_ik(pelvis + np.array([0.0, sign * hip_y, 0.0]), foot)
        rot[:, idx(f"{side}_thigh")], rot[:, idx(f"{side}_shin")], rot[:, idx(f"{side}_foot")] = hip, knee, ankle
    # Arms swing against the legs: the right arm forward while the left foot is ahead (a turn about the torso's -Y
    # swings a hanging arm forward).
    swing = 0.25 * np.sin(2 * np.pi * (t - phase_s) / (cfg.stride_m / cfg.speed_m_s) - 0.5 * np.pi)
    y = np.array([0.0, 1.0, 0.0])
    for side, sign in (("right", 1.0), ("left", -1.0)):
        hang = quat.from_euler(np.broadcast_to(ARM_HANG * np.array([sign, 1.0, sign]), (t.size, 3)), "xyz")
        rot[:, idx(f"{side}_upper_arm")] = quat.mul(quat.from_axis_angle(y, -sign * swing), hang)
        rot[:, idx(f"{side}_lower_arm")] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.full(t.size, sign * 0.2))
    return CharacterMotion(name, pelvis, quat.identity((t.size,)), rot), pelvis


def make_duo_clip(config: DuoConfig | None = None) -> Clip:
    cfg = config or DuoConfig()
    frames = int(round(cfg.seconds * cfg.fps))
    t = np.arange(frames) / cfg.fps
    v = cfg.speed_m_s
    # Right-angle crossing: the closest distance of two points on crossing lines, |dt| v / sqrt(2), sets B's lead.
    lead = cfg.pass_gap_m * np.sqrt(2.0) / v
    a_local, _ = _walker(t, cfg, 0.0, NAMES[0])
    b_local, _ = _walker(t, cfg, 0.37, NAMES[1])
    a = place_motion(a_local, (-v * cfg.crossing_s, 0.0, 0.0), 0.0)
    b = place_motion(b_local, (0.0, -v * (cfg.crossing_s - lead), 0.0), 90.0)

    torso_a = a.root_pos_w + [0.0, 0.0, TORSO_CENTRE_Z]
    torso_b = b.root_pos_w + [0.0, 0.0, TORSO_CENTRE_Z]
    artifacts = {"torsos_overlap": {"characters": list(NAMES), "closest_centre_distance_m": cfg.pass_gap_m,
                                    "frames": _frames_where(np.linalg.norm(torso_a - torso_b, axis=-1)
                                                            < 2 * TORSO_RADIUS)}}
    if cfg.arm_into_chest:
        idx = HUMANOID.body_index
        # A's frame is the world shifted (yaw 0, torso upright): the shoulder and B's chest in A's torso frame.
        shoulder = HUMANOID.offsets[idx("right_upper_arm")]
        chest_b = torso_b - a.root_pos_w - HUMANOID.offsets[idx("torso")]
        towards = shoulder - chest_b
        towards /= np.linalg.norm(towards, axis=-1, keepdims=True)
        target = chest_b + towards * (TORSO_RADIUS + HAND_RADIUS - cfg.push_depth_m)
        sh_q, el_q = arm_ik(np.broadcast_to(shoulder, target.shape), target)
        s0, s1 = cfg.push_s
        w = smoothstep((t - (s0 - 0.2)) / 0.2) * (1.0 - smoothstep((t - s1) / 0.2))
        ua, la = idx("right_upper_arm"), idx("right_lower_arm")
        a.joint_rot_b[:, ua] = quat.slerp(a.joint_rot_b[:, ua], sh_q, w)
        a.joint_rot_b[:, la] = quat.slerp(a.joint_rot_b[:, la], el_q, w)
        hand = _hand_positions(a)
        depth = TORSO_RADIUS + HAND_RADIUS - np.linalg.norm(hand - torso_b, axis=-1)
        artifacts["arm_into_chest"] = {"character": NAMES[0], "body": "right_hand", "into": [NAMES[1], "torso"],
                                       "depth_m": cfg.push_depth_m, "frames": _frames_where(depth > 0.0)}
    a.joint_rot_b = quat.continuous(a.joint_rot_b)
    return Clip(cfg.fps, [a, b], name="demo_duo_crossing",
                meta={"generator": "warpclean demo --duo", "config": asdict(cfg), "artifacts": artifacts}).validate()


def _hand_positions(motion: CharacterMotion) -> np.ndarray:
    """World position [T, 3] of the right hand by forward kinematics on the host (float64)."""
    ch = motion.character
    chain = [ch.body_index(n) for n in ("pelvis", "torso", "right_upper_arm", "right_lower_arm", "right_hand")]
    pos, rot = motion.root_pos_w.copy(), motion.root_rot_w.copy()
    for b in chain[1:]:
        pos = pos + quat.rotate(rot, np.broadcast_to(ch.offsets[b], pos.shape))
        rot = quat.mul(rot, motion.joint_rot_b[:, b])
    return pos


def _frames_where(mask: np.ndarray) -> list[int]:
    idx = np.flatnonzero(mask)
    return [int(idx[0]), int(idx[-1])] if idx.size else []
