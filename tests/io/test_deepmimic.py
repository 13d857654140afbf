"""DeepMimic JSON import: axis change, joint mapping, shoulder rest offset, frame rates, real clips, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import DEEPMIMIC, needs_shared
from warpclean import quat
from warpclean.character import HUMANOID
from warpclean.errors import InputError
from warpclean.io.deepmimic import load_deepmimic
from warpclean.io.importers import import_motion
from warpclean.io.retarget import lowest_foot_point
from warpclean.kinematics import body_transforms

IDENT = [1.0, 0.0, 0.0, 0.0]  # w x y z
NAMES = HUMANOID.body_names


def rest_row(dt=1 / 30, root=(0.0, 0.85, 0.0), root_q=IDENT, knee=0.0, elbow=0.0) -> list[float]:
    """A DeepMimic row with every joint at zero unless given (their rest: arms hanging down)."""
    row = [dt, *root, *root_q]
    for width in (4, 4, 4, 1, 4, 4, 1, 4, 1, 4, 4, 1):  # chest, neck, r hip, knee, ankle, shoulder, elbow, left...
        row += IDENT if width == 4 else [0.0]
    row[8 + 4 + 4 + 4] = knee  # right knee
    row[8 + 4 + 4 + 4 + 1 + 4 + 4] = elbow  # right elbow
    return row


def write(tmp_path, rows, name="clip.txt", loop="none"):
    path = tmp_path / name
    path.write_text(json.dumps({"Loop": loop, "Frames": rows}))
    return path


def fk(clip):
    return body_transforms(clip.characters[0], "cpu")


def test_axes_and_rest_pose_arms_hang_down(tmp_path):
    # root at DeepMimic (1, 0.85, 0.5): x forward, y up, z right -> ours (1, -0.5, 0.85)
    clip = load_deepmimic(write(tmp_path, [rest_row(root=(1.0, 0.85, 0.5)), rest_row(root=(1.0, 0.85, 0.5))]))
    pos, _ = fk(clip)
    np.testing.assert_allclose(pos[0, 0], [1.0, -0.5, 0.85], atol=1e-6)
    for side, s in (("right", -1), ("left", 1)):
        sh, el, ha = (pos[0, NAMES.index(f"{side}_{b}")] for b in ("upper_arm", "lower_arm", "hand"))
        # DeepMimic's zero pose: elbow 0.274788 m straight below the shoulder, hand 0.258947 m below the elbow
        np.testing.assert_allclose(el - sh, [0, 0, -0.274788], atol=1e-6)
        np.testing.assert_allclose(ha - el, [0, 0, -0.258947], atol=1e-6)
        assert s * (sh[1] - pos[0, 0, 1]) > 0.15  # right shoulder on our -Y side
    # feet flat: foot box bottom 0.05 m below the ankle
    foot = pos[0, NAMES.index("right_foot")]
    assert abs(lowest_foot_point(clip.characters[0])[0] - (foot[2] - 0.05)) < 1e-6


def test_root_yaw_knee_and_elbow_signs(tmp_path):
    # root turned +90 deg about DeepMimic's up (y) = +90 deg about our up (z): forward x -> our +y
    yaw = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]
    rows = [rest_row(root_q=yaw, knee=-1.0, elbow=1.0)] * 2  # DeepMimic knees bend negative, elbows positive
    clip = load_deepmimic(write(tmp_path, rows))
    m = clip.characters[0]
    np.testing.assert_allclose(quat.rotate(m.root_rot_w[0], [1.0, 0, 0]), [0, 1.0, 0], atol=1e-6)
    knee = m.joint_rot_b[0, NAMES.index("right_shin")]
    np.testing.assert_allclose(quat.to_rotvec(knee), [0, 1.0, 0], atol=1e-6)  # our knee bends about +Y, positive
    elbow = m.joint_rot_b[0, NAMES.index("right_lower_arm")]
    np.testing.assert_allclose(quat.to_rotvec(elbow), [0, 0, 1.0], atol=1e-6)  # right elbow +Z (range [0, 2.79])
    pos, rot = fk(clip)
    # bent knee: the ankle moves backwards (opposite to the facing direction), elbow bend brings the hand forward
    fwd = quat.rotate(m.root_rot_w[0], [1.0, 0, 0])
    shin, foot = pos[0, NAMES.index("right_shin")], pos[0, NAMES.index("right_foot")]
    assert np.dot(foot - shin, fwd) < -0.3
    el, ha = pos[0, NAMES.index("right_lower_arm")], pos[0, NAMES.index("right_hand")]
    assert np.dot(ha - el, fwd) > 0.2


def test_left_elbow_mirrors(tmp_path):
    row = rest_row()
    row[-1] = 1.0  # left elbow, DeepMimic +1 rad
    clip = load_deepmimic(write(tmp_path, [row, row]))
    m = clip.characters[0]
    np.testing.assert_allclose(quat.to_rotvec(m.joint_rot_b[0, NAMES.index("left_lower_arm")]), [0, 0, -1.0],
                               atol=1e-6)  # our left elbow range is [-2.79, 0]
    pos, _ = fk(clip)
    fwd = np.array([1.0, 0, 0])
    assert np.dot(pos[0, NAMES.index("left_hand")] - pos[0, NAMES.index("left_lower_arm")], fwd) > 0.2


def test_fps_from_dt_and_trim(tmp_path):
    rows = [rest_row(dt=0.033332) for _ in range(10)]
    rows[-1][0] = 0.0  # DeepMimic's last row has dt 0
    clip = load_deepmimic(write(tmp_path, rows), start=2, end=7)
    assert clip.fps == 30.0 and clip.frames == 5 and "resampled" not in clip.meta


def test_varying_dt_is_resampled(tmp_path):
    rows = [rest_row(dt=d, root=(x, 0.85, 0.0)) for d, x in ((0.1, 0.0), (0.2, 1.0), (0.1, 3.0), (0.0, 4.0))]
    clip = load_deepmimic(write(tmp_path, rows))
    # times 0, 0.1, 0.3, 0.4 -> 10 fps: 5 frames; the root x at t = 0.2 lies halfway between 1 and 3
    assert clip.fps == 10.0 and clip.frames == 5 and "resampled" in clip.meta
    np.testing.assert_allclose(clip.characters[0].root_pos_w[:, 0], [0.0, 1.0, 2.0, 3.0, 4.0], atol=1e-9)


@pytest.mark.parametrize("content, problem", [
    ('{"Loop": "wrap", "Frames": [[0.03, 1, 2', "malformed JSON"),
    ('{"Loop": "wrap", "Frames": []}', "zero frames"),
    ('{"Loop": "wrap"}', "no 'Frames'"),
    ('{"Frames": [[0.03, 1, 2, 3]]}', "frame 0 has 4 values"),
    ('{"Frames": [[0.03' + ", 0" * 43 + '], [NaN' + ", 0" * 43 + ']]}', "non-finite"),
    ('{"Frames": [[0.03' + ", 0" * 42 + ', "x"]]}', "not a number"),
])
def test_bad_input(tmp_path, content, problem):
    path = tmp_path / "bad.txt"
    path.write_text(content)
    with pytest.raises(InputError) as err:
        import_motion(path)
    assert str(path) in str(err.value) and problem in str(err.value)


@pytest.mark.parametrize("column, joint", [(4, "root"), (8, "chest"), (8 + 4 + 4 + 4 + 1 + 4, "right_shoulder")])
def test_a_zero_quaternion_is_named_without_a_warning(tmp_path, column, joint):
    rows = [rest_row() for _ in range(8)]
    rows[5][column:column + 4] = [0.0, 0.0, 0.0, 0.0]
    path = write(tmp_path, rows)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's divide warning must not come before the refusal
        with pytest.raises(InputError, match=f"frame 5: the {joint} rotation quaternion has zero length"):
            load_deepmimic(path)
        with pytest.raises(InputError, match="frame 5: "):
            load_deepmimic(path, start=2)  # counted in the file, not from the trim


def test_import_cli_refuses_a_zero_quaternion_in_one_line(tmp_path):
    import subprocess
    import sys

    rows = [rest_row() for _ in range(8)]
    rows[3][4:8] = [0.0, 0.0, 0.0, 0.0]
    path = write(tmp_path, rows)
    proc = subprocess.run([sys.executable, "-m", "warpclean", "import", str(path), "-o", str(tmp_path / "o.usda")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and not (tmp_path / "o.usda").exists()
    assert proc.stderr.strip().splitlines() == [
        f"warpclean import: {path}: frame 3: the root rotation quaternion has zero length"]


def test_bad_frame_rates(tmp_path):
    for dts, problem in (([0.0, 0.0, 0.0], "duration of 0"), ([10.0, 10.0, 0.0], "outside")):
        path = write(tmp_path, [rest_row(dt=d) for d in dts], name="rate.txt")
        with pytest.raises(InputError) as err:
            load_deepmimic(path)
        assert str(path) in str(err.value) and problem in str(err.value)


def test_missing_file_and_bvh_only_options(tmp_path):
    with pytest.raises(InputError, match="file not found") as err:
        import_motion(tmp_path / "nope.txt")
    assert "nope.txt" in str(err.value)
    path = write(tmp_path, [rest_row(), rest_row()])
    with pytest.raises(InputError, match="BVH files only"):
        import_motion(path, units="cm")


# ------------------------------------------------------------------------------------------ the real clips


def _feet_and_pelvis(clip):
    m = clip.characters[0]
    pos, rot = fk(clip)
    lows, speeds = [], []
    for name in HUMANOID.foot_bodies:
        b = NAMES.index(name)
        shape = HUMANOID.bodies[b].shapes[0]
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * shape.half_extents
        corners = corners + np.asarray(shape.p0)
        lows.append((pos[:, b, None, :] + quat.rotate(rot[:, b, None, :], corners[None]))[..., 2].min(axis=1))
        speeds.append(np.linalg.norm(np.gradient(pos[:, b, :2], axis=0), axis=1) * clip.fps)
    return m, pos, rot, np.array(lows), np.array(speeds)


@needs_shared(DEEPMIMIC)
@pytest.mark.parametrize("name", ["walk", "run", "jog"])
def test_real_locomotion_clips(name):
    clip = import_motion(DEEPMIMIC / f"humanoid3d_{name}.txt")
    assert clip.fps == 30.0
    m, pos, rot, lows, speeds = _feet_and_pelvis(clip)
    z = m.root_pos_w[:, 2]
    assert 0.8 <= np.median(z) <= 0.95
    # walk and jog stay inside 0.8-0.95 m; the run's stance compression takes the pelvis to 0.77 m
    assert z.max() <= 0.95 and z.min() >= (0.75 if name == "run" else 0.8)
    for foot in range(2):
        stance = speeds[foot] < 0.5  # a planted foot hardly moves
        assert stance.sum() >= 3
        assert np.abs(lows[foot][stance]).max() < 0.03, (name, foot, lows[foot][stance])
    # knees bend forward: the knee lies ahead of the hip-ankle midpoint, in the pelvis's heading
    inv = quat.conj(rot[:, 0])
    for side in ("left", "right"):
        th, sh, ft = (NAMES.index(f"{side}_{b}") for b in ("thigh", "shin", "foot"))
        ahead = quat.rotate(inv, pos[:, sh] - 0.5 * (pos[:, th] + pos[:, ft]))[:, 0]
        assert ahead.min() > -0.005 and ahead.mean() > 0.05


@needs_shared(DEEPMIMIC)
def test_walk_arms_hang_by_the_hips():
    """The check that catches a wrong shoulder offset: in a walk the hands swing by the hips, not out to the sides."""
    clip = import_motion(DEEPMIMIC / "humanoid3d_walk.txt")
    m, pos, rot, _, _ = _feet_and_pelvis(clip)
    inv = quat.conj(rot[:, 0])
    for side, s in (("left", 1.0), ("right", -1.0)):
        sh, el, ha = (NAMES.index(f"{side}_{b}") for b in ("upper_arm", "lower_arm", "hand"))
        hand_b = quat.rotate(inv, pos[:, ha] - pos[:, 0])  # in the pelvis frame
        assert np.abs(pos[:, ha, 2] - pos[:, 0, 2]).max() < 0.15  # hands at hip height
        assert (s * hand_b[:, 1]).max() < 0.35 and (s * hand_b[:, 1]).min() > 0.1  # beside the hips, own side
        assert (pos[:, sh, 2] - pos[:, el, 2]).min() > 0.2  # elbows well below the shoulders
        assert quat.rotate(inv, pos[:, ha] - pos[:, el])[:, 0].mean() > 0.03  # forearms bend forward


@needs_shared(DEEPMIMIC)
def test_every_real_clip_imports():
    for path in sorted(DEEPMIMIC.glob("humanoid3d_*.txt")):
        clip = import_motion(path)
        assert clip.frames > 10 and clip.fps in (16.0, 30.0, 60.0), path.name
    assert "resampled" in import_motion(DEEPMIMIC / "humanoid3d_roll.txt").meta
