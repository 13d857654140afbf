"""A punch that lands inside the other character's torso, composed from one punching clip (issue 5's benchmark).

The shared DeepMimic punch is a jab at head height (the fist at full reach is 1.34 m up, above a standing torso's
top at ~1.23 m), so two punchers face to face meet arm in arm. This builds what the issue names instead:
- the puncher: the clip with its punching arm aimed lower, at the receiver's torso: the upper arm turned down about
  the horizontal axis across the punch, by the angle that brings the fist at full reach to the height of the
  receiver's torso centre, weighted by how far the fist is out (0 with the arm in, smoothstep to 1 near full reach),
  so the guard and the wind-up keep their captured pose;
- the receiver: the same clip's first pose, held (a boxer standing in guard), turned to face the punch and placed
  so that the fist, at its deepest over the clip, is `depth_m` inside its torso sphere.

    from punch_clip import punch_into_torso
    clip, info = punch_into_torso(load_deepmimic(".../humanoid3d_punch.txt"), depth_m=0.05)
"""

from __future__ import annotations

import numpy as np

from warpclean import quat
from warpclean.clip import CharacterMotion, Clip
from warpclean.edit.compose import place_motion
from warpclean.curves import smoothstep
from warpclean.kinematics import body_transforms

UP = np.array([0.0, 0.0, 1.0])


def _sphere_centre(motion: CharacterMotion, frame: int, body: str, shape: str) -> tuple[np.ndarray, float]:
    """World centre and radius of one sphere shape of `body` at `frame`."""
    ch = motion.character
    b = ch.body_index(body)
    s = next(s for s in ch.bodies[b].shapes if s.name == shape)
    pos, rot = body_transforms(motion, "cpu")
    return pos[frame, b] + quat.rotate(rot[frame, b], np.asarray(s.p0, float)), float(s.radius)


def aim_arm(motion: CharacterMotion, side: str, target_z: float, reach_from: float = 0.5,
            reach_full: float = 0.9) -> tuple[CharacterMotion, dict]:
    """A copy of `motion` whose `side` arm is turned down (or up) so that the hand at its furthest horizontal reach
    from the shoulder is at height target_z (m); the turn is weighted by the reach (fraction of the furthest):
    0 below reach_from, smoothstep to 1 at reach_full."""
    ch = motion.character
    ua, hand = ch.body_index(f"{side}_upper_arm"), ch.body_index(f"{side}_hand")
    pos, rot = body_transforms(motion, "cpu")
    arm = pos[:, hand] - pos[:, ua]  # shoulder -> hand, world
    horiz = np.linalg.norm(arm[:, :2], axis=1)
    peak = int(np.argmax(horiz))
    punch_dir = np.array([arm[peak, 0], arm[peak, 1], 0.0]) / max(horiz[peak], 1e-9)
    axis = np.cross(UP, punch_dir)  # horizontal, across the punch: a positive turn takes the hand down
    h, v = float(arm[peak] @ punch_dir), float(arm[peak, 2])
    length = float(np.hypot(h, v))
    drop = target_z - float(pos[peak, ua, 2])  # wanted hand height above the shoulder
    if abs(drop) > length:
        raise ValueError(f"a hand {length:.2f} m from the shoulder cannot reach {target_z:.2f} m")
    theta = float(np.arctan2(v, h) - np.arcsin(drop / length))
    reach = np.clip(arm @ punch_dir, 0.0, None) / max(horiz[peak], 1e-9)
    weight = smoothstep((reach - reach_from) / (reach_full - reach_from))
    swing = quat.from_axis_angle(np.broadcast_to(axis, (motion.frames, 3)), theta * weight)
    parent_w = quat.normalize(rot[:, ch.parents[ua]])
    out = motion.copy()
    out.joint_rot_b[:, ua] = quat.normalize(quat.mul(quat.conj(parent_w), quat.mul(swing, rot[:, ua])))
    new_pos, _ = body_transforms(out, "cpu")
    return out, {"side": side, "peak_frame": peak, "turn_deg": float(np.degrees(theta)),
                 "punch_dir": punch_dir.tolist(), "hand_z_before_m": float(pos[peak, hand, 2]),
                 "hand_z_after_m": float(new_pos[peak, hand, 2]),
                 "turned_frames": int(np.count_nonzero(weight > 1e-6))}


def held_pose(motion: CharacterMotion, frame: int, frames: int, name: str) -> CharacterMotion:
    """`motion`'s pose at `frame` held for `frames` frames, as a character called `name`."""
    idx = np.full(frames, frame)
    return CharacterMotion(name, motion.root_pos_w[idx].copy(), motion.root_rot_w[idx].copy(),
                           motion.joint_rot_b[idx].copy(), motion.character)


def _inter_max(clip: Clip, device: str) -> float:
    from warpclean.analysis.artifacts import analyze

    return float(analyze(clip, device).inter_penetration_m.max())


def punch_into_torso(punch: Clip, depth_m: float = 0.05, side: str = "right", receiver_frame: int = 0,
                     device: str = "cpu") -> tuple[Clip, dict]:
    """(clip, record): the puncher and a receiver whose torso the fist enters by depth_m at its deepest (measured
    by the analysis; its worst pair is the fist in the torso). The record also says how much further back the
    receiver would stand for the fist only to touch (inter-character rho <= 1 mm): the placement is the artifact,
    each character's own motion its clean original."""
    src = punch.characters[0]
    receiver = held_pose(src, receiver_frame, src.frames, "receiver")
    torso_c, torso_r = _sphere_centre(receiver, 0, "torso", "torso")
    puncher, aim = aim_arm(src, side, float(torso_c[2]))
    puncher.name = "puncher"
    peak = aim["peak_frame"]
    d = np.asarray(aim["punch_dir"])
    hand_c, hand_r = _sphere_centre(puncher, peak, f"{side}_hand", f"{side}_hand")
    yaw = float(np.degrees(quat.yaw(puncher.root_rot_w[peak]) - quat.yaw(receiver.root_rot_w[0]))) + 180.0
    turned = place_motion(receiver, yaw_deg=yaw)
    c, _ = _sphere_centre(turned, 0, "torso", "torso")
    touch = hand_c + d * (hand_r + torso_r) - c  # receiver offset with the torso touching the fist at full reach

    def clip_at(back_m: float, name: str) -> Clip:
        """The receiver `back_m` further along the punch than touching at full reach."""
        off = touch + d * back_m
        return Clip(punch.fps, [puncher, place_motion(receiver, offset_m=(off[0], off[1], 0.0), yaw_deg=yaw)],
                    name, punch.source, [], {}, punch.asset)

    def back_for(depth: float) -> float:
        """Bisection on the receiver's distance: deepest penetration over the clip = depth (+- 0.5 mm)."""
        lo, hi = -0.3, 0.5  # inter rho falls as the receiver stands back
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if _inter_max(clip_at(mid, "probe"), device) > depth:
                lo = mid
            else:
                hi = mid
            if hi - lo < 5e-4:
                break
        return hi

    back = back_for(depth_m)
    clip = clip_at(back, "punch_torso")
    record = {"aim": aim, "depth_m": depth_m, "receiver_frame": receiver_frame, "receiver_yaw_deg": yaw,
              "inter_max_m": _inter_max(clip, device), "touching_back_m": back_for(1e-3) - back}
    clip.meta["punch_into_torso"] = record
    return clip, record
