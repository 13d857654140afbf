"""Key layers: blending against a per-frame NumPy reference, the USD layer as plain time samples, --from-dcc, bad
input."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdUtils, Vt

from warpclean import quat
from warpclean.character import HUMANOID
from warpclean.cli import main
from warpclean.clip import CharacterMotion, Clip
from warpclean.demos.duo import make_duo_clip
from warpclean.demos.step_reach import make_demo_clip
from warpclean.errors import InputError
from warpclean.io.usd_clip import save_clip
from warpclean.keys import (JointKeys, KeyLayer, blend_keys, check_keys, displaced_stance_feet, inside_windows,
                            key_frame_weight, key_pose_weight, key_rotation, key_start_weight, keyable_joints,
                            keys_for_clip, load_keys, save_keys)

BODY = keyable_joints()
TOL = 1e-9  # float64 blend vs the reference: rotation angle, rad


def random_clip(frames=60, fps=30.0, seed=123) -> Clip:
    rng = np.random.default_rng(seed)
    rot = quat.normalize(rng.normal(size=(frames, HUMANOID.body_count, 4)))
    rot[:, 0] = (0, 0, 0, 1)
    motion = CharacterMotion("A", rng.normal(size=(frames, 3)), quat.normalize(rng.normal(size=(frames, 4))), rot)
    return Clip(fps, [motion], "random")


def random_layer(clip: Clip, seed=123) -> KeyLayer:
    rng = np.random.default_rng(seed)
    keys = {"right_shoulder": JointKeys(np.array([10, 14, 40]), quat.normalize(rng.normal(size=(3, 4)))),
            "left_knee": JointKeys(np.array([30]), quat.normalize(rng.normal(size=(1, 4))))}
    return KeyLayer(clip.fps, clip.frames, {"A": keys}, clip.name)


# ---- an independent reference: one frame at a time, SLERP as a * exp(t log(a^-1 b))
def _log(q):
    q = q if q[3] >= 0 else -q
    s = np.linalg.norm(q[:3])
    return np.zeros(3) if s < 1e-15 else q[:3] / s * 2.0 * np.arctan2(s, q[3])


def _exp(v):
    a = np.linalg.norm(v)
    return np.array([0, 0, 0, 1.0]) if a < 1e-15 else np.concatenate([v / a * np.sin(a / 2), [np.cos(a / 2)]])


def _slerp(a, b, t):
    return quat.mul(a, _exp(t * _log(quat.mul(quat.conj(a), b))))


def reference_blend(rot, frames, keys, half):
    out = rot.copy()
    for f in range(len(rot)):
        w = max((0.5 * (1 + np.cos(np.pi * abs(f - k) / half)) if abs(f - k) < half else 0.0) for k in frames)
        if w == 0.0:
            continue
        if f <= frames[0]:
            target = keys[0]
        elif f >= frames[-1]:
            target = keys[-1]
        else:
            i = max(i for i in range(len(frames)) if frames[i] <= f)
            target = _slerp(keys[i], keys[i + 1], (f - frames[i]) / (frames[i + 1] - frames[i]))
        out[f] = _slerp(rot[f], target, w)
    return out


def _angle(a, b):
    return quat.angle(quat.mul(quat.conj(a), b))


def test_blend_matches_numpy_reference():
    clip, window = random_clip(), 0.4  # half width 6 frames: keys 10 and 14 overlap
    layer = random_layer(clip)
    out = blend_keys(clip, layer, window)
    half = 0.5 * window * clip.fps
    for joint, k in layer.keys["A"].items():
        b = BODY[joint]
        expected = reference_blend(clip.characters[0].joint_rot_b[:, b], k.frames, k.rot_b, half)
        assert _angle(out.characters[0].joint_rot_b[:, b], expected).max() < TOL
        # keyed frames reach the key exactly; frames outside every window of the joint are bit-for-bit the input
        assert _angle(out.characters[0].joint_rot_b[k.frames, b], k.rot_b).max() < TOL
        d = np.abs(np.arange(clip.frames)[:, None] - k.frames[None]).min(axis=1)
        far = d >= half
        assert far.sum() > 20
        np.testing.assert_array_equal(out.characters[0].joint_rot_b[far, b], clip.characters[0].joint_rot_b[far, b])
    others = [i for i in range(HUMANOID.body_count) if i not in (BODY["right_shoulder"], BODY["left_knee"])]
    np.testing.assert_array_equal(out.characters[0].joint_rot_b[:, others], clip.characters[0].joint_rot_b[:, others])
    np.testing.assert_array_equal(out.characters[0].root_pos_w, clip.characters[0].root_pos_w)
    np.testing.assert_array_equal(out.characters[0].root_rot_w, clip.characters[0].root_rot_w)
    # the input clip is not changed
    np.testing.assert_array_equal(clip.characters[0].joint_rot_b, random_clip().characters[0].joint_rot_b)


def test_zero_window_changes_only_keyed_frames():
    clip = random_clip()
    layer = random_layer(clip)
    out = blend_keys(clip, layer, 0.0)
    b = BODY["right_shoulder"]
    changed = np.flatnonzero((out.characters[0].joint_rot_b[:, b] != clip.characters[0].joint_rot_b[:, b]).any(-1))
    np.testing.assert_array_equal(changed, [10, 14, 40])


def test_frame_weights_and_windows():
    clip = random_clip()
    layer = random_layer(clip)
    w = key_frame_weight(layer, clip, 0.4, 3.0)
    assert w.shape == (1, clip.frames)
    np.testing.assert_allclose(w[0, [10, 14, 30, 40]], 3.0)
    inside = inside_windows(layer, clip, 0.4)
    np.testing.assert_array_equal(w[0, ~inside], 1.0)
    assert (w[0, inside] > 1.0).all()
    np.testing.assert_array_equal(np.flatnonzero(inside), np.r_[5:20, 25:46])  # half width 6 frames


def test_pose_weights_only_on_keyed_joints_about_their_keys():
    clip = random_clip()
    layer = random_layer(clip)
    w = key_pose_weight(layer, clip, 0.4, 5.0)
    assert w.shape == (1, clip.frames, HUMANOID.body_count)
    sh, kn = BODY["right_shoulder"], BODY["left_knee"]
    np.testing.assert_allclose(w[0, [10, 14, 40], sh], 5.0)
    np.testing.assert_allclose(w[0, 30, kn], 5.0)
    others = np.setdiff1d(np.arange(HUMANOID.body_count), [sh, kn])
    np.testing.assert_array_equal(w[0][:, others], 1.0)  # joints nobody keyed: the plain pose term
    # each keyed joint's weight follows its own raised-cosine window (half width 6 frames)
    np.testing.assert_array_equal(np.flatnonzero(w[0, :, kn] > 1.0), np.r_[25:36])
    np.testing.assert_array_equal(np.flatnonzero(w[0, :, sh] > 1.0), np.r_[5:20, 35:46])
    np.testing.assert_allclose(w[0, 27, kn], 1.0 + 4.0 * 0.5 * (1 + np.cos(np.pi * 3 / 6)))
    with pytest.raises(InputError):
        key_pose_weight(layer, clip, 0.4, 0.5)


def test_start_weights_cover_each_window_and_its_lead_up():
    clip = random_clip()
    layer = random_layer(clip)  # shoulder keys 10, 14, 40; knee 30
    w = key_start_weight(layer, clip, 0.2, 3.0)  # half width 3 frames: windows 8-16, 38-42, 28-32; lead 6 frames
    expected = np.ones(clip.frames)
    expected[2:17] = expected[22:43] = 3.0
    np.testing.assert_array_equal(w, expected)
    with pytest.raises(InputError):
        key_start_weight(layer, clip, 0.2, 0.0)


def test_control_rate_frame_weight_keeps_single_keyed_frames():
    from warpclean.env.reference import control_frame_weight

    w = np.ones((1, 121))
    w[0, 41] = 4.0  # a key on an odd 60 fps frame lands on a 30 Hz frame, not averaged away
    out = control_frame_weight(w, 60.0, 30.0, 61)
    assert out.shape == (1, 61) and out[0].max() == 4.0 and (out[0] > 1).sum() == 1
    np.testing.assert_array_equal(control_frame_weight(w, 30.0, 30.0, 121), w)
    per_body = np.ones((1, 121, 3))
    per_body[0, 41, 2] = 4.0  # per-body weights [M, T, B] resample the same way, body by body
    out = control_frame_weight(per_body, 60.0, 30.0, 61)
    assert out.shape == (1, 61, 3) and out[0, :, 2].max() == 4.0 and (out > 1).sum() == 1


def test_cli_key_layer_reads_back_as_plain_time_samples(tmp_path):
    clip = make_demo_clip()
    src = tmp_path / "refined.usda"
    save_clip(clip, src)
    out = tmp_path / "keys.usda"
    rc = main(["key", str(src), "--frame", "40", "--joint", "right_shoulder=10,-20,60", "--joint", "right_elbow=45",
               "--frame", "70", "--joint", "right_knee=30", "--frame", "75", "--joint", "right_knee=50",
               "-o", str(out)])
    assert rc == 0
    stage = Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == clip.fps
    root = stage.GetDefaultPrim()
    assert root.GetPath() == "/Keys"
    assert list(root.GetCustomData()["warpclean"]["skeleton"]) == HUMANOID.joint_paths
    prim = stage.GetPrimAtPath("/Keys/Performer")
    sh = prim.GetAttribute("warpclean:key:right_shoulder")
    assert sh.GetTimeSamples() == [40.0]
    q = sh.Get(40)
    expected = quat.from_euler(np.radians([10, -20, 60]), "xyz")  # x y z w
    assert q.GetReal() == pytest.approx(expected[3], abs=1e-6)
    np.testing.assert_allclose(list(q.GetImaginary()), expected[:3], atol=1e-6)
    knee = prim.GetAttribute("warpclean:key:right_knee")
    assert knee.GetTimeSamples() == [70.0, 75.0]
    np.testing.assert_allclose([knee.Get(70).GetReal(), *knee.Get(70).GetImaginary()],
                               [np.cos(np.radians(15)), 0, np.sin(np.radians(15)), 0], atol=1e-6)  # about +y
    assert not prim.GetAttribute("warpclean:key:left_knee")
    layer = load_keys(out)
    assert layer.key_count() == 4
    np.testing.assert_array_equal(layer.keys["Performer"]["right_knee"].frames, [70, 75])


def test_from_dcc_finds_the_edited_frames(tmp_path, capsys):
    base = make_demo_clip()
    edited = base.copy()
    m = edited.characters[0]
    frames = np.arange(50, 56)
    bump = quat.from_euler(np.radians([0.0, 0.0, 12.0]), "xyz")
    m.joint_rot_b[frames, BODY["left_shoulder"]] = quat.mul(m.joint_rot_b[frames, BODY["left_shoulder"]], bump)
    m.joint_rot_b[[60], BODY["left_knee"]] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(70.0))
    m.joint_rot_b[80, BODY["neck"]] = quat.mul(m.joint_rot_b[80, BODY["neck"]],
                                               quat.from_euler(np.radians([0.2, 0, 0]), "xyz"))  # below tolerance
    m.root_pos_w[90] += (0.0, 0.0, 0.05)
    save_clip(base, tmp_path / "base.usda")
    save_clip(edited, tmp_path / "edited.usda")
    out = tmp_path / "keys.usda"
    assert main(["key", "--from-dcc", str(tmp_path / "edited.usda"), "--base", str(tmp_path / "base.usda"),
                 "-o", str(out)]) == 0
    assert "root" in capsys.readouterr().out  # the root edit is reported, not keyed
    layer = load_keys(out)
    keys = layer.keys["Performer"]
    assert sorted(keys) == ["left_knee", "left_shoulder"]
    np.testing.assert_array_equal(keys["left_shoulder"].frames, frames)
    np.testing.assert_array_equal(keys["left_knee"].frames, [60])
    assert _angle(keys["left_shoulder"].rot_b, m.joint_rot_b[frames, BODY["left_shoulder"]]).max() < 1e-6
    # blended back into the base with any window, the edited frames are the edit (float32 of the USD round trip)
    blended = blend_keys(base, layer, 0.3)
    assert _angle(blended.characters[0].joint_rot_b[frames, BODY["left_shoulder"]],
                  m.joint_rot_b[frames, BODY["left_shoulder"]]).max() < 1e-6


def test_from_dcc_without_changes_is_refused(tmp_path):
    base = make_demo_clip()
    save_clip(base, tmp_path / "base.usda")
    rc = main(["key", "--from-dcc", str(tmp_path / "base.usda"), "--base", str(tmp_path / "base.usda"),
               "-o", str(tmp_path / "k.usda")])
    assert rc == 2 and not (tmp_path / "k.usda").exists()


# ---- edits exported by a DCC: Blender's layout, written here without Blender (tests/test_blender.py runs Blender)


def write_like_blender(clip: Clip, path, start: float = 0.0, fps: float | None = None):
    """`clip` laid out as Blender 5.0.1's USD export writes one of our clips after its USD import: no SkelRoot, each
    character re-rooted as /root/<character>/<armature object>/<armature data> (a Skeleton, its SkelAnimation under
    it), the armatures named Skeleton, Skeleton_001, ... in the order given (so the character loads under that
    name), time codes from `start`, and samples written by USD's sparse value writer, as Blender's are (a sample
    that repeats the one before is left out: the demo's still tail)."""
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(fps or clip.fps)
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(start + clip.frames - 1)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/root").GetPrim())
    writer = UsdUtils.SparseValueWriter()
    for i, m in enumerate(clip.characters):
        suffix = f"_{i:03d}" if i else ""
        UsdGeom.Xform.Define(stage, f"/root/{m.name}")
        UsdGeom.Xform.Define(stage, f"/root/{m.name}/Skeleton{suffix}")
        skel = UsdSkel.Skeleton.Define(stage, f"/root/{m.name}/Skeleton{suffix}/Skeleton{suffix}")
        skel.CreateJointsAttr(HUMANOID.joint_paths)
        anim = UsdSkel.Animation.Define(stage, f"{skel.GetPath()}/Animation{suffix}")
        anim.CreateJointsAttr(HUMANOID.joint_paths)
        UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
        tr_attr, rot_attr = anim.CreateTranslationsAttr(), anim.CreateRotationsAttr()
        for f in range(clip.frames):
            tr = np.array(HUMANOID.offsets, np.float32)
            tr[0] = m.root_pos_w[f]
            rot = np.array(m.joint_rot_b[f], np.float32)
            rot[0] = m.root_rot_w[f]
            writer.SetAttribute(tr_attr, Vt.Vec3fArray.FromNumpy(tr), start + f)
            writer.SetAttribute(rot_attr, Vt.QuatfArray.FromNumpy(rot), start + f)
    stage.GetRootLayer().Export(str(path))
    return path


def bent_elbow(clip: Clip, character: int = 0, frame: int = 40, degrees: float = 30.0) -> Clip:
    """A copy of `clip` with one character's right elbow bent `degrees` further at one frame, as an animator re-keys
    it."""
    edited = clip.copy()
    m, b = edited.characters[character], BODY["right_elbow"]
    m.joint_rot_b[frame, b] = quat.mul(m.joint_rot_b[frame, b],
                                       quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(degrees)))
    return edited


def test_from_dcc_pairs_a_reroot_and_renamed_character_by_its_skeleton(tmp_path, capsys):
    base = make_demo_clip()
    save_clip(base, tmp_path / "refined.usda")
    edited = bent_elbow(base)
    write_like_blender(edited, tmp_path / "edited.usda")
    stage = Usd.Stage.Open(str(tmp_path / "edited.usda"))
    assert stage.GetPrimAtPath("/root/Performer/Skeleton/Skeleton").IsA(UsdSkel.Skeleton)
    anim = stage.GetPrimAtPath("/root/Performer/Skeleton/Skeleton/Animation")
    assert len(anim.GetAttribute("rotations").GetTimeSamples()) < base.frames  # sparse, like Blender's
    out = tmp_path / "keys.usda"
    assert main(["key", "--from-dcc", str(tmp_path / "edited.usda"), "--base", str(tmp_path / "refined.usda"),
                 "-o", str(out)]) == 0
    assert "character 'Skeleton' is the base's 'Performer'" in capsys.readouterr().out
    layer = load_keys(out)
    assert list(layer.keys) == ["Performer"] and list(layer.keys["Performer"]) == ["right_elbow"]
    key = layer.keys["Performer"]["right_elbow"]
    np.testing.assert_array_equal(key.frames, [40])
    assert _angle(key.rot_b[0], edited.characters[0].joint_rot_b[40, BODY["right_elbow"]]) < 1e-6
    # the unedited export: nothing to key, one line, exit 2, no file
    write_like_blender(base, tmp_path / "unedited.usda")
    out2 = tmp_path / "keys2.usda"
    rc = main(["key", "--from-dcc", str(tmp_path / "unedited.usda"), "--base", str(tmp_path / "refined.usda"),
               "-o", str(out2)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "unedited.usda: no keys: " in err[0] and not out2.exists(), err


def test_from_dcc_pairs_several_renamed_characters_by_their_root_paths(tmp_path, capsys):
    base = make_duo_clip()
    a, b = (c.name for c in base.characters)
    save_clip(base, tmp_path / "base.usda")
    edited = bent_elbow(base, character=1)
    edited.characters.reverse()  # Blender writes its armatures in its own order
    write_like_blender(edited, tmp_path / "edited.usda")
    out = tmp_path / "keys.usda"
    assert main(["key", "--from-dcc", str(tmp_path / "edited.usda"), "--base", str(tmp_path / "base.usda"),
                 "-o", str(out)]) == 0
    said = capsys.readouterr().out
    assert f"'Skeleton' is the base's '{b}'" in said and f"'Skeleton_001' is the base's '{a}'" in said, said
    layer = load_keys(out)
    assert list(layer.keys) == [b] and list(layer.keys[b]) == ["right_elbow"]
    np.testing.assert_array_equal(layer.keys[b]["right_elbow"].frames, [40])


def _refused(capsys, tmp_path, edited, base) -> str:
    out = tmp_path / "k.usda"
    rc = main(["key", "--from-dcc", str(edited), "--base", str(base), "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and str(edited) in err[0] and not out.exists(), (rc, err)
    return err[0]


def test_from_dcc_refuses_what_cannot_be_paired(tmp_path, capsys):
    demo = make_demo_clip()
    save_clip(demo, tmp_path / "demo.usda")
    # two characters on one root path, both renamed: nothing tells them apart
    twin = demo.characters[0].copy()
    twin.name = "Twin"
    twins = Clip(demo.fps, [demo.characters[0], twin], "twins")
    save_clip(twins, tmp_path / "twins.usda")
    write_like_blender(bent_elbow(twins), tmp_path / "twins_edited.usda")
    assert "root paths do not tell which is which" in _refused(capsys, tmp_path, tmp_path / "twins_edited.usda",
                                                               tmp_path / "twins.usda")
    # another number of characters
    write_like_blender(bent_elbow(demo), tmp_path / "one.usda")
    assert "1 character(s) ['Skeleton'], the base has 2" in _refused(capsys, tmp_path, tmp_path / "one.usda",
                                                                      tmp_path / "twins.usda")
    # other frames: the time codes start at 1 (Blender's default scene), or Blender's 24 fps was left on
    write_like_blender(bent_elbow(demo), tmp_path / "late.usda", start=1.0)
    assert "(time codes 1..120), the base clip 120 frames at 30 fps (time codes 0..119)" in _refused(
        capsys, tmp_path, tmp_path / "late.usda", tmp_path / "demo.usda")
    write_like_blender(bent_elbow(demo), tmp_path / "24fps.usda", fps=24.0)
    assert "set it to 30 fps before exporting" in _refused(capsys, tmp_path, tmp_path / "24fps.usda",
                                                           tmp_path / "demo.usda")


def test_reclean_pairs_one_characters_keys_with_a_one_character_clip(tmp_path, capsys):
    """Keys taken against a DCC's export of the clip carry its name for the character ('Skeleton')."""
    demo = make_demo_clip()
    src = save_clip(demo, tmp_path / "refined.usda")
    layer = KeyLayer(demo.fps, demo.frames, {"Skeleton": {"neck": JointKeys(np.array([5]), quat.identity((1,)))}})
    assert list(keys_for_clip(layer, demo).keys) == ["Performer"]
    save_keys(layer, tmp_path / "keys.usda")
    out = tmp_path / "refined2.usda"
    rc = main(["reclean", str(src), "--keys", str(tmp_path / "keys.usda"), "--from", str(tmp_path / "no_run"),
               "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "not a warpclean run directory" in err[0], err  # past the keys' check
    # with several characters a name the clip lacks stays refused
    duo = make_duo_clip()
    assert list(keys_for_clip(layer, duo).keys) == ["Skeleton"]
    with pytest.raises(InputError, match="keys for character 'Skeleton'"):
        check_keys(keys_for_clip(layer, duo), duo)


def test_other_skeleton_and_out_of_range_keys_are_refused(tmp_path, capsys):
    clip = make_demo_clip()
    src = tmp_path / "refined.usda"
    save_clip(clip, src)
    # another skeleton: the same layout with a foreign joint list
    good = tmp_path / "keys.usda"
    layer = KeyLayer(clip.fps, clip.frames, {"Performer": {"neck": JointKeys(np.array([5]), quat.identity((1,)))}})
    save_keys(layer, good)
    foreign = tmp_path / "foreign.usda"
    foreign.write_text(good.read_text().replace('"pelvis/torso/head"', '"pelvis/spine/head"'))
    with pytest.raises(InputError, match="another skeleton"):
        load_keys(foreign)
    # beyond the clip's frames
    late = tmp_path / "late.usda"
    save_keys(KeyLayer(clip.fps, 500, {"Performer": {"neck": JointKeys(np.array([300]), quat.identity((1,)))}}),
              late)
    with pytest.raises(InputError, match="frame 300 is outside"):
        check_keys(load_keys(late), clip)
    with pytest.raises(InputError, match="fps"):
        check_keys(KeyLayer(60.0, clip.frames, layer.keys), clip)
    with pytest.raises(InputError, match="character 'Bob'"):
        check_keys(KeyLayer(clip.fps, clip.frames, {"Bob": layer.keys["Performer"]}), clip)
    # through the CLI: one line, exit 2, nothing written (the keys are checked before any run directory is read)
    for keys in (foreign, late):
        out = tmp_path / "refined2.usda"
        rc = main(["reclean", str(src), "--keys", str(keys), "--from", str(tmp_path / "no_run"), "-o", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and str(keys) in err[0]
        assert not out.exists()
    # a key with a non-frame time code, and a file that is no key layer
    off = tmp_path / "off.usda"
    off.write_text(good.read_text().replace("5: (", "5.5: ("))
    with pytest.raises(InputError, match="not on a frame"):
        load_keys(off)
    with pytest.raises(InputError, match="not a warpclean key layer"):
        load_keys(src)
    junk = tmp_path / "junk_keys.usda"
    junk.write_text("this is not USD\n")
    with pytest.raises(InputError, match="not a readable USD layer .*is not a valid usda layer"):
        load_keys(junk)
    root_key = KeyLayer(clip.fps, clip.frames, {"Performer": {"root": JointKeys(np.array([1]), quat.identity((1,)))}})
    save_keys(root_key, tmp_path / "root.usda")
    with pytest.raises(InputError, match="unknown or unkeyable joint 'root'"):
        load_keys(tmp_path / "root.usda")


# ---- keys that move every planted foot


def one_key(clip: Clip, joint: str, degrees, frame: int) -> KeyLayer:
    rot = key_rotation(HUMANOID, joint, degrees)
    return KeyLayer(clip.fps, clip.frames, {clip.characters[0].name: {joint: JointKeys(np.array([frame]), rot[None])}},
                    clip.name)


def planted(clip: Clip, right: bool, left: bool) -> dict:
    name = clip.characters[0].name
    return {(name, "right_foot"): np.full(clip.frames, right), (name, "left_foot"): np.full(clip.frames, left)}


@pytest.mark.parametrize("right, left, flagged", [(True, False, True), (True, True, False), (False, True, False),
                                                  (False, False, False)],
                         ids=["only-the-keyed-leg-planted", "both-planted", "the-other-leg-planted", "in-flight"])
def test_a_knee_bent_on_the_only_stance_leg_is_flagged(right, left, flagged):
    clip = make_demo_clip()
    layer = one_key(clip, "right_knee", [50.0], 60)
    found = displaced_stance_feet(blend_keys(clip, layer, 0.5), clip, layer, planted(clip, right, left))
    if not flagged:
        assert found == []
        return
    (d,) = found
    assert (d["character"], d["frame"], d["foot"]) == (clip.characters[0].name, 60, "right_foot")
    assert d["lift_m"] > 0.0  # bending the knee with the hip held raises the foot
    assert np.hypot(d["lift_m"], d["slide_m"]) > 0.03


def test_an_arm_key_moves_no_foot():
    clip = make_demo_clip()
    layer = one_key(clip, "left_elbow", [-80.0], 60)
    assert displaced_stance_feet(blend_keys(clip, layer, 0.5), clip, layer, planted(clip, True, False)) == []
