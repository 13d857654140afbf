"""`export --onto`: a clip goes back onto the BVH skeleton it was imported from (the inverse of the retarget).

The synthetic rig is test_retarget's Mixamo-style one (other axes, centimetres, XYZ channels, A-pose, a 3-joint
spine, neck, clavicles, toes) with a finger added under the left hand: joints we do not simulate must pass through.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import CMU_BVH, needs_shared
from test_retarget import foreign_bvh, our_motion
from warpclean import quat
from warpclean.cli import main
from warpclean.curves import smoothstep
from warpclean.errors import InputError
from warpclean.io.bvh import BvhJoint, BvhMotion, format_bvh, read_bvh
from warpclean.io.importers import export_bvh, import_motion
from warpclean.io.retarget_inverse import euler_near, export_onto, retarget_onto
from warpclean.io.usd_clip import load_clip, save_clip

TOL_RAD = 1e-3  # the issue's: unchanged joints reproduce the source within this


def rig_with_finger(frames: int = 40) -> BvhMotion:
    bvh = foreign_bvh(our_motion(frames))
    hand = bvh.names.index("mixamorig:LeftHand")
    rng = np.random.default_rng(123)
    finger = BvhJoint("mixamorig:LeftHandIndex1", hand, np.array([0.0, -9.0, 0.0]),
                      ["Zrotation", "Xrotation", "Yrotation"], np.array([0.0, -3.0, 0.0]))
    angles = np.degrees(np.cumsum(rng.normal(size=(frames, 3)) * 0.05, axis=0))
    return BvhMotion(bvh.joints + [finger], bvh.frame_time, np.concatenate([bvh.values, angles], 1), bvh.source)


def _write(tmp_path, bvh, name="source.bvh"):
    path = tmp_path / name
    path.write_text(format_bvh(bvh, decimals=8))
    return path


def _source(tmp_path, frames=40):
    """The rig written to a file, and as the file reads (joints in its depth-first order)."""
    path = _write(tmp_path, rig_with_finger(frames))
    return path, read_bvh(path)


def _through_usd(clip, tmp_path, name="clip.usda"):
    """As the CLI sees a clip: saved and loaded (float32 rotations)."""
    return load_clip(save_clip(clip, tmp_path / name))


def local_angle_error(a: BvhMotion, b: BvhMotion) -> np.ndarray:
    """[J] worst angle (rad) between the two motions' local rotations per joint (same hierarchy)."""
    assert a.names == b.names
    return quat.angle(quat.mul(quat.conj(a.local_rotations()), b.local_rotations())).max(axis=0)


def test_euler_near_picks_the_source_branch():
    rng = np.random.default_rng(123)
    for order in ("zxy", "xyz", "zyx", "yxz"):
        ang = rng.uniform(-3.0, 3.0, (200, 3)) + 2 * np.pi * rng.integers(-1, 2, (200, 3))  # any branch, any turn
        q = quat.from_euler(ang, order)
        np.testing.assert_allclose(euler_near(q, order, ang + rng.normal(size=ang.shape) * 0.01), ang, atol=1e-9)
        back = euler_near(q, order, np.zeros_like(ang))
        assert quat.angle(quat.mul(quat.conj(q), quat.from_euler(back, order))).max() < 1e-9


def test_unchanged_clip_reproduces_the_source(tmp_path):
    path, src = _source(tmp_path)
    clip = _through_usd(import_motion(path), tmp_path)
    out = tmp_path / "out.bvh"
    result = export_onto(clip, path, out)
    got = read_bvh(out)
    assert got.names == src.names and got.frames == src.frames and got.frame_time == pytest.approx(src.frame_time)
    for a, b in zip(got.joints, src.joints):
        assert a.channels == b.channels and np.allclose(a.offset, b.offset, atol=1e-6)
    err = local_angle_error(src, got)
    assert err.max() < TOL_RAD, dict(zip(src.names, err))
    # the channels themselves, not only the rotations: same Euler branch, same turns
    np.testing.assert_allclose(got.values, src.values, atol=np.degrees(TOL_RAD))
    # joints we do not simulate passed through: the finger, the spine between Hips and Spine2, the clavicles
    for name in ("mixamorig:LeftHandIndex1", "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:LeftShoulder",
                 "mixamorig:Neck", "mixamorig:LeftToeBase"):
        assert name in result.passed_through
    assert result.mapped["torso"] == "mixamorig:Spine2" and not result.notes


def changed(clip):
    """The clip with its legs, root and one arm changed from frame 1 on (frame 0 kept: the import grounds on it)."""
    out = clip.copy()
    m = out.characters[0]
    names = m.character.body_names
    t = m.frames
    w = smoothstep(np.arange(t) / (t - 1) * 3.0)  # 0 at frame 0, 1 from a third of the clip on
    m.root_pos_w = m.root_pos_w + w[:, None] * np.array([0.05, -0.03, 0.04])
    x = np.broadcast_to([1.0, 0.0, 0.0], (t, 3))
    y = np.broadcast_to([0.0, 1.0, 0.0], (t, 3))
    m.joint_rot_b[:, names.index("right_thigh")] = quat.mul(m.joint_rot_b[:, names.index("right_thigh")],
                                                            quat.from_axis_angle(x, 0.2 * w))
    m.joint_rot_b[:, names.index("right_shin")] = quat.mul(m.joint_rot_b[:, names.index("right_shin")],
                                                           quat.from_axis_angle(y, 0.3 * w))  # the knee's hinge
    m.joint_rot_b[:, names.index("left_upper_arm")] = quat.mul(m.joint_rot_b[:, names.index("left_upper_arm")],
                                                               quat.from_axis_angle(x, -0.4 * w))
    return out


def test_changed_motion_goes_onto_the_rig_and_back(tmp_path):
    path, src = _source(tmp_path)
    raw = import_motion(path)
    refined = _through_usd(changed(raw), tmp_path, "refined.usda")
    out = tmp_path / "onto.bvh"
    export_onto(refined, path, out)
    got = read_bvh(out)
    # imported again, the written rig gives the refined motion
    back = import_motion(out).characters[0]
    want = refined.characters[0]
    np.testing.assert_allclose(back.root_pos_w, want.root_pos_w, atol=1e-5)
    assert quat.angle(quat.mul(quat.conj(want.root_rot_w), back.root_rot_w)).max() < 1e-5
    err = quat.angle(quat.mul(quat.conj(want.joint_rot_b), back.joint_rot_b)).max(axis=0)
    assert err.max() < 1e-4, dict(zip(want.character.body_names, err))
    # what the cleanup did not touch comes back as it was: head, spine, right arm, left leg, the finger
    err = dict(zip(src.names, local_angle_error(src, got)))
    for name in ("mixamorig:Spine", "mixamorig:Spine2", "mixamorig:Head", "mixamorig:RightArm",
                 "mixamorig:RightForeArm", "mixamorig:LeftUpLeg", "mixamorig:LeftFoot", "mixamorig:LeftHandIndex1",
                 "mixamorig:LeftForeArm", "mixamorig:LeftHand"):
        assert err[name] < TOL_RAD, (name, err[name])
    # and what it changed did change
    for name in ("mixamorig:RightUpLeg", "mixamorig:RightLeg", "mixamorig:LeftArm"):
        assert err[name] > 0.1, (name, err[name])


def test_our_own_skeleton_goes_back_too(tmp_path):
    raw_src = tmp_path / "ours.bvh"
    from warpclean.clip import Clip

    export_bvh(Clip(30.0, [our_motion(30)], "ours"), raw_src)
    raw = import_motion(raw_src)
    assert raw.meta["own_skeleton"]
    refined = _through_usd(changed(raw), tmp_path)
    out = tmp_path / "back.bvh"
    export_onto(refined, raw_src, out)
    back = import_motion(out).characters[0]
    want = refined.characters[0]
    np.testing.assert_allclose(back.root_pos_w, want.root_pos_w, atol=1e-5)
    assert quat.angle(quat.mul(quat.conj(want.joint_rot_b), back.joint_rot_b)).max() < 1e-4
    # unchanged, it is the source itself
    same = tmp_path / "same.bvh"
    export_onto(_through_usd(raw, tmp_path, "raw.usda"), raw_src, same)
    assert local_angle_error(read_bvh(raw_src), read_bvh(same)).max() < TOL_RAD


def test_onto_a_bvh_that_is_not_the_source(tmp_path):
    path = _write(tmp_path, rig_with_finger(40))
    clip = import_motion(path)
    other = _write(tmp_path, rig_with_finger(30), "other.bvh")
    with pytest.raises(InputError) as err:
        retarget_onto(clip, other)
    assert str(err.value).startswith(str(other)) and "frames" in str(err.value)
    with pytest.raises(InputError, match="file not found"):
        retarget_onto(clip, tmp_path / "missing.bvh")
    out = tmp_path / "o.bvh"
    out.write_text("keep")
    with pytest.raises(InputError, match="exists"):
        export_onto(clip, path, out)
    assert out.read_text() == "keep"


def test_cli_export_onto(tmp_path, capsys):
    path = _write(tmp_path, rig_with_finger(20))
    clip_path = save_clip(import_motion(path), tmp_path / "clip.usda")
    out = tmp_path / "cli.bvh"
    assert main(["export", str(clip_path), "--onto", str(path), "-o", str(out)]) == 0
    assert "on the rig of" in capsys.readouterr().out
    assert local_angle_error(read_bvh(path), read_bvh(out)).max() < TOL_RAD
    assert main(["export", str(clip_path), "--onto", str(tmp_path / "nope.bvh"), "-o", str(tmp_path / "x.bvh")]) == 2
    assert not (tmp_path / "x.bvh").exists()


@needs_shared(CMU_BVH)
def test_cmu_take_goes_back_onto_its_rig(tmp_path):
    clip = _through_usd(import_motion(CMU_BVH, start=1, end=241), tmp_path)
    out = tmp_path / "cmu_onto.bvh"
    result = export_onto(clip, CMU_BVH, out)
    got = read_bvh(out)
    src = read_bvh(CMU_BVH).trimmed(1, 241)
    assert got.frames == 240 and got.names == src.names
    err = local_angle_error(src, got)
    assert err.max() < TOL_RAD, src.names[int(np.argmax(err))]
    np.testing.assert_allclose(got.local_translations()[:, 0], src.local_translations()[:, 0], atol=1e-4)
    assert "LHipJoint" in result.passed_through and "LowerBack" in result.passed_through
