"""The kick demo: our own keyframed kick with a ball whose recorded flight starts before the foot gets there.

The motion (legs by `step_reach.leg_ik`, keys by `step_reach.keyed`, the pelvis upright facing +X): stand, the right
foot swings back, then forward through the ball's place and up into a follow-through, and comes back beside the left
foot; the arms counter-swing. The ball (a football: 0.11 m, 0.43 kg) is put in by `kicked_ball` as on any kicking clip:
at rest on the ground in front of the right foot until the launch frame, where the foot's box is `foot_gap_m` (10 cm)
short of it (the capture "missed" the contact, a phantom contact on purpose), then flying off at the speed the swinging
foot (2.3 m/s) can give it, touching down ~0.8 m on and rolling.

Recorded in `clip.meta["kick"]`: launch frame, foot gap, foot and launch velocities, landing frame and point.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .. import quat
from ..character import HUMANOID
from ..clip import CharacterMotion, Clip
from .step_reach import ANKLE_HEIGHT, STAND_HEIGHT, keyed, leg_ik
from ..edit.kicked_ball import KickedBallCfg, add_kicked_ball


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
    loft_deg: float | None = 25.0
    """Launch angle of the ball, deg: a chip. Steeper than the foot's own travel at the launch (10 deg up), so the
    policy has to strike under the ball; None would launch it along the foot (`kicked_ball`), a 1.6-cm skim. Its
    speed is what the swinging foot gives it."""
    ball_radius: float = 0.11
    """m (a size 5 football)."""
    ball_mass: float = 0.43
    """kg."""
    ball_friction: float = 0.6
    ball_restitution: float = 0.6
    strike_restitution: float = 0.6
    """Restitution the record's launch speed is computed with. The ball's nominal 0.6, not the simulator's e^-2
    that `kicked_ball` defaults to: the demo's shipped policy (trained on an H100 and fine-tuned on the CPU) was
    trained on this record and reaches it (18 cm from the mark), so it strikes at about 3.2 m/s where the keys move
    at 2.3; a record at the simulator's restitution needs that policy trained again."""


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


def make_kick_clip(config: KickConfig | None = None) -> Clip:
    """The kick demo clip (one character and a ball prop), validated."""
    cfg = config or KickConfig()
    frames = int(round(cfg.seconds * cfg.fps))
    t = np.arange(frames) / cfg.fps
    motion = _kick_motion(cfg, t)
    launch = int(round(cfg.launch_s * cfg.fps))
    clip = Clip(cfg.fps, [motion], name="demo_kick",
                meta={"generator": "warpclean demo --kick", "config": asdict(cfg)})
    ball = KickedBallCfg(foot="right_foot", strike_frame=launch, gap_m=cfg.foot_gap_m, loft_deg=cfg.loft_deg,
                         radius=cfg.ball_radius, mass=cfg.ball_mass, friction=cfg.ball_friction,
                         restitution=cfg.ball_restitution, strike_restitution=cfg.strike_restitution,
                         flight="impact")
    return add_kicked_ball(clip, ball, source="warpclean demo --kick")
