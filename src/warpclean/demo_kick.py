"""The kick demo: our own keyframed kick with a ball whose recorded flight starts before the foot gets there.

The motion (legs by `demo.leg_ik`, keys by `demo.keyed`, the pelvis upright facing +X): stand, the right foot
swings back, then forward through the ball's place and up into a follow-through, and comes back beside the left
foot; the arms counter-swing. The ball (a football: 0.11 m, 0.43 kg) rests on the ground in front of the right foot
until the launch frame, then flies a ballistic arc (gravity only, no drag) until it is back on the ground, where
it stays. At the launch frame the right foot's box is `foot_gap_m` (10 cm) short of the ball: the capture "missed"
the contact, a phantom contact on purpose. The ball is placed by solving for that gap with the analysis' own
distance (`analysis.props.sphere_shape_distance_np`), so the gap is exact to float32 FK.

Recorded in `clip.meta["kick"]`: launch frame, foot gap, launch velocity, landing frame and point.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from . import quat
from .character import HUMANOID
from .clip import CharacterMotion, Clip, Prop
from .demo import ANKLE_HEIGHT, STAND_HEIGHT, keyed, leg_ik

GRAVITY = 9.81  # m/s^2, -Z


@dataclass
class KickConfig:
    fps: float = 30.0
    """Frames per second of the authored clip."""
    seconds: float = 3.0
    """Length of the clip, s."""
    launch_s: float = 0.9
    """Time of the recorded launch (the ball's last frame at rest), s; snapped to a frame."""
    foot_gap_m: float = 0.10
    """Gap between the kicking foot and the ball at the launch frame, m (the phantom contact)."""
    launch_velocity: tuple[float, float, float] = (7.0, 0.0, 3.5)
    """The ball's velocity right after the launch, m/s (world, +X forward)."""
    ball_radius: float = 0.11
    """m (a size 5 football)."""
    ball_mass: float = 0.43
    """kg."""
    ball_friction: float = 0.6
    ball_restitution: float = 0.6


def _kick_motion(cfg: KickConfig, t: np.ndarray) -> CharacterMotion:
    ch = HUMANOID
    idx = ch.body_index
    frames = t.shape[0]
    hip_y = ch.offsets[idx("left_thigh"), 1]
    rest_r = [0.0, -hip_y, ANKLE_HEIGHT]
    # The right ankle: back, forward through the ball's place (moving fast at the launch), follow-through, back.
    right_foot = keyed(t, [(0.3, rest_r), (0.65, [-0.30, -hip_y, 0.22]), (1.15, [0.45, -hip_y, 0.35]),
                           (1.8, [0.12, -hip_y, 0.12]), (2.3, rest_r)])
    right_foot[:, 2] -= 0.17 * np.sin(np.pi * np.clip((t - 0.65) / 0.5, 0.0, 1.0))  # the swing dips to the ball
    left_foot = np.tile([0.0, hip_y, ANKLE_HEIGHT], (frames, 1))
    # The pelvis sinks and leans its weight over the stance (left) foot while the right leg swings.
    pelvis = keyed(t, [(0.0, [0.0, 0.0, STAND_HEIGHT - 0.03]), (0.4, [-0.02, 0.04, STAND_HEIGHT - 0.06]),
                       (0.9, [0.04, 0.05, STAND_HEIGHT - 0.07]), (1.4, [0.03, 0.04, STAND_HEIGHT - 0.05]),
                       (2.3, [0.0, 0.0, STAND_HEIGHT - 0.03])])
    rot = quat.identity((frames, ch.body_count))
    for side, foot, sign in (("right", right_foot, -1.0), ("left", left_foot, 1.0)):
        hip, knee, ankle = leg_ik(pelvis + np.array([0.0, sign * hip_y, 0.0]), foot)
        rot[:, idx(f"{side}_thigh")], rot[:, idx(f"{side}_shin")], rot[:, idx(f"{side}_foot")] = hip, knee, ankle
    # Arms out for balance, counter-swinging the kick (Euler XYZ, rad, local frames as in demo.py).
    r_shoulder = keyed(t, [(0.0, [1.35, 0.0, 0.15]), (0.65, [0.9, 0.0, -0.5]), (1.0, [0.9, 0.0, 0.6]),
                           (2.3, [1.35, 0.0, 0.15])])
    l_shoulder = keyed(t, [(0.0, [-1.35, 0.0, -0.15]), (0.65, [-0.8, 0.0, 0.5]), (1.0, [-0.8, 0.0, -0.6]),
                           (2.3, [-1.35, 0.0, -0.15])])
    torso = keyed(t, [(0.0, [0.0, 0.05, 0.0]), (0.65, [0.0, 0.0, 0.2]), (1.0, [0.0, 0.1, -0.2]),
                      (2.3, [0.0, 0.05, 0.0])])
    rot[:, idx("torso")] = quat.from_euler(torso, "xyz")
    rot[:, idx("right_upper_arm")] = quat.from_euler(r_shoulder, "xyz")
    rot[:, idx("left_upper_arm")] = quat.from_euler(l_shoulder, "xyz")
    elbow = np.full(frames, 0.3)
    rot[:, idx("right_lower_arm")] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), elbow)
    rot[:, idx("left_lower_arm")] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), -elbow)
    return CharacterMotion("Performer", pelvis, quat.identity((frames,)), quat.continuous(rot))


def _foot_gap(motion: CharacterMotion, frame: int, centre: np.ndarray, radius: float) -> float:
    """Gap (m) between a ball at `centre` and the right foot's shapes at `frame`, by the analysis' distance."""
    from .analysis.props import sphere_shape_distance_np
    from .kernels.ground import SHAPE_BOX
    from .kinematics import body_transforms

    pos, rot = body_transforms(motion, "cpu")
    b = motion.character.body_index("right_foot")
    gaps = []
    for s in motion.character.bodies[b].shapes:
        p0, p1, r = s.capsule_fit()
        half = np.zeros(3) if s.half_extents is None else np.asarray(s.half_extents, float)
        kind = SHAPE_BOX if s.kind == "box" else 0
        gaps.append(float(sphere_shape_distance_np(centre, radius, pos[frame, b].astype(np.float64),
                                                   rot[frame, b].astype(np.float64), np.array(kind), p0, p1,
                                                   np.array(r), half)))
    return min(gaps)


def _ball_flight(cfg: KickConfig, start: np.ndarray, launch: int, frames: int) -> tuple[np.ndarray, int]:
    """Centres [T, 3]: at rest at `start` up to `launch`, then the ballistic arc, then resting where it landed."""
    dt = (np.arange(frames) - launch) / cfg.fps
    v = np.asarray(cfg.launch_velocity, float)
    flight = start + v * dt[:, None] + np.array([0.0, 0.0, -0.5 * GRAVITY]) * (dt**2)[:, None]
    t_land = 2.0 * v[2] / GRAVITY
    landing = start + v * t_land * np.array([1.0, 1.0, 0.0])
    pos = np.where((dt <= 0)[:, None], start, np.where((dt >= t_land)[:, None], landing, flight))
    landed = int(np.flatnonzero(dt >= t_land)[0]) if (dt >= t_land).any() else -1
    return pos, landed


def make_kick_clip(config: KickConfig | None = None) -> Clip:
    """The kick demo clip (one character and a ball prop), validated."""
    cfg = config or KickConfig()
    frames = int(round(cfg.seconds * cfg.fps))
    t = np.arange(frames) / cfg.fps
    motion = _kick_motion(cfg, t)
    launch = int(round(cfg.launch_s * cfg.fps))
    hip_y = HUMANOID.offsets[HUMANOID.body_index("left_thigh"), 1]
    # Put the ball on the ground in front of the right foot, `foot_gap_m` away at the launch frame: the gap grows
    # with x at slope <= 1, so the fixed-point step converges.
    centre = np.array([0.3, -hip_y, cfg.ball_radius])
    for _ in range(20):
        err = cfg.foot_gap_m - _foot_gap(motion, launch, centre, cfg.ball_radius)
        centre[0] += err
        if abs(err) < 1e-7:
            break
    pos, landed = _ball_flight(cfg, centre, launch, frames)
    ball = Prop("Ball", cfg.ball_radius, cfg.ball_mass, pos, quat.identity((frames,)), cfg.ball_friction,
                cfg.ball_restitution)
    kick = {"launch_frame": launch, "foot": "right_foot", "foot_gap_m": cfg.foot_gap_m,
            "ball_rest_m": centre.tolist(), "landing_frame": landed, "landing_point_m": pos[-1].tolist()}
    return Clip(cfg.fps, [motion], name="demo_kick", props=[ball],
                meta={"generator": "warpclean demo --kick", "config": asdict(cfg), "kick": kick,
                      "artifacts": {"phantom_contact": {"prop": "Ball", "frames": [launch],
                                                        "gap_m": cfg.foot_gap_m}}}).validate()
