"""The issue-5 punch into the torso (benchmarks/punch_clip.py): the arm aimed lower, the receiver placed by the
analysis."""

import sys
from pathlib import Path

import numpy as np

from conftest import DEEPMIMIC, needs_shared
from warpclean import quat
from warpclean.character import HUMANOID
from warpclean.clip import CharacterMotion, Clip
from warpclean.kinematics import body_transforms

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from punch_clip import aim_arm, punch_into_torso  # noqa: E402


def _reaching_motion(frames=21) -> CharacterMotion:
    """The right arm swings from hanging to pointing forward (a slow punch), then back; the rest is the rest pose
    (a T-pose: the arm along -Y, turned down to hang first)."""
    ua = HUMANOID.body_index("right_upper_arm")
    swing = -np.radians(90.0) * np.sin(np.linspace(0.0, np.pi, frames))
    joint = quat.identity((frames, HUMANOID.body_count))
    hang = quat.from_axis_angle(np.broadcast_to([1.0, 0.0, 0.0], (frames, 3)), np.full(frames, np.pi / 2))
    joint[:, ua] = quat.mul(quat.from_axis_angle(np.broadcast_to([0.0, 1.0, 0.0], (frames, 3)), swing), hang)
    root = np.tile([0.0, 0.0, 0.9], (frames, 1))
    return CharacterMotion("a", root, quat.identity((frames,)), joint, HUMANOID)


def test_aim_arm_brings_the_hand_to_the_target_height_at_full_reach_only():
    m = _reaching_motion()
    hand, ua = HUMANOID.body_index("right_hand"), HUMANOID.body_index("right_upper_arm")
    pos, _ = body_transforms(m, "cpu")
    arm = pos[:, hand] - pos[:, ua]
    peak = int(np.argmax(np.linalg.norm(arm[:, :2], axis=1)))
    target = float(pos[peak, hand, 2]) - 0.2
    out, info = aim_arm(m, "right", target)
    new, _ = body_transforms(out, "cpu")
    assert info["peak_frame"] == peak and abs(new[peak, hand, 2] - target) < 1e-5
    assert info["turn_deg"] > 0  # down
    # arm in (reach below half of the furthest): untouched; every other joint untouched everywhere
    reach = (arm @ np.array(info["punch_dir"])) / np.linalg.norm(arm[peak, :2])
    still = reach < 0.5
    assert still.any() and np.allclose(out.joint_rot_b[still], m.joint_rot_b[still])
    others = [b for b in range(HUMANOID.body_count) if b != ua]
    assert np.allclose(out.joint_rot_b[:, others], m.joint_rot_b[:, others])
    # the hand goes down monotonically with the weight: never above where it was
    assert np.all(new[:, hand, 2] <= pos[:, hand, 2] + 1e-6)


@needs_shared(DEEPMIMIC)
def test_the_shared_punch_lands_the_requested_depth_inside_a_standing_torso():
    from warpclean.analysis.artifacts import analyze
    from warpclean.io.deepmimic import load_deepmimic

    clip, info = punch_into_torso(load_deepmimic(DEEPMIMIC / "humanoid3d_punch.txt"), depth_m=0.05)
    assert isinstance(clip, Clip) and [c.name for c in clip.characters] == ["puncher", "receiver"]
    r = analyze(clip, device="cpu")
    ip = r.inter_penetration_m
    assert abs(ip.max() - 0.05) < 1e-3
    assert r.pair_names[r.inter_worst_pair[int(ip.argmax())]] == ["puncher", "right_hand", "receiver", "torso"]
    receiver = clip.characters[1]
    assert np.ptp(receiver.root_pos_w, axis=0).max() == 0.0  # standing still
    assert info["touching_back_m"] > 0.0
