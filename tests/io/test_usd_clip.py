"""The USD clip format: lossless round trips, the stage metadata DCCs read, and every bad input refused cleanly."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

import warpclean
from warpclean import HUMANOID, InputError, quat
from warpclean.clip import CharacterMotion, Clip
from warpclean.io.usd_clip import ROOT_POSITION_ATTR, load_clip, save_clip
from warpclean.kinematics import body_transforms
from warpclean.paths import humanoid_asset

NB = HUMANOID.body_count


# ------------------------------------------------------------------------------------------------------- helpers


def author_skeleton_asset(path: Path, joints: list[str] | None = None) -> Path:
    """A minimal character asset with the contract's paths: /Humanoid (SkelRoot) and /Humanoid/Skeleton."""
    joints = HUMANOID.joint_paths if joints is None else joints
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdSkel.Root.Define(stage, "/Humanoid")
    stage.SetDefaultPrim(root.GetPrim())
    skel = UsdSkel.Skeleton.Define(stage, "/Humanoid/Skeleton")
    skel.CreateJointsAttr(joints)
    n = len(joints)
    offsets, rest = HUMANOID.offsets[:n], HUMANOID.rest_positions[:n]
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d().SetTranslate(Gf.Vec3d(*o)) for o in offsets]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d().SetTranslate(Gf.Vec3d(*p)) for p in rest]))
    stage.GetRootLayer().Export(str(path))
    return path


@pytest.fixture(scope="module")
def asset(tmp_path_factory) -> Path:
    """The committed character asset once it exists; a stand-in with the same contract until then."""
    try:
        real = humanoid_asset()
        if real.is_file():
            return real
    except FileNotFoundError:
        pass
    return author_skeleton_asset(tmp_path_factory.mktemp("asset") / "humanoid.usda")


def random_motion(rng, name: str, frames: int, origin=(0.0, 0.0, 0.0)) -> CharacterMotion:
    joint = quat.normalize(rng.normal(size=(frames, NB, 4)))
    joint[:, 0] = quat.identity()
    root_pos = rng.normal(size=(frames, 3)) + np.asarray(origin)
    return CharacterMotion(name, root_pos, quat.normalize(rng.normal(size=(frames, 4))), joint)


def two_character_clip(frames: int = 20) -> Clip:
    rng = np.random.default_rng(123)
    # bob stands far from the origin, where float32 translations alone would lose about 1e-5 m
    return Clip(30.0, [random_motion(rng, "alice", frames), random_motion(rng, "bob", frames, (300.0, -700.0, 1.0))],
                name="pair", source="/data/pair.bvh", meta={"importer": "test", "scale": 0.5, "frames": [0, 19]})


def assert_same_rotations(a: np.ndarray, b: np.ndarray, atol: float = 1e-6):
    """Equal as quaternions up to the sign, component by component."""
    sign = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(a, sign * b, atol=atol, rtol=0)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture()
def saved(tmp_path, asset) -> Path:
    """A small saved one-character clip to corrupt."""
    rng = np.random.default_rng(123)
    clip = Clip(24.0, [random_motion(rng, "solo", 8)], name="solo")
    return save_clip(clip, tmp_path / "solo.usda", asset=asset)


def edit_layer(path: Path, edit) -> None:
    """Change a saved clip at the Sdf level, as another tool (or a broken one) would."""
    layer = Sdf.Layer.FindOrOpen(str(path))
    edit(layer)
    layer.Save()


# ---------------------------------------------------------------------------------------------------- round trip


@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_round_trip_two_characters_is_lossless(tmp_path, asset, suffix):
    clip = two_character_clip()
    out = save_clip(clip, tmp_path / f"pair{suffix}", asset=asset)
    back = load_clip(out)
    assert back.fps == clip.fps and back.frames == clip.frames and back.name == "pair"
    assert [c.name for c in back.characters] == ["alice", "bob"]
    assert back.source == str(out)
    assert back.meta == {**clip.meta, "source": "/data/pair.bvh"}
    for a, b in zip(clip.characters, back.characters):
        assert_same_rotations(b.root_rot_w, a.root_rot_w)
        assert_same_rotations(b.joint_rot_b, a.joint_rot_b)
        np.testing.assert_allclose(b.root_pos_w, a.root_pos_w, atol=1e-6, rtol=0)
        np.testing.assert_array_equal(b.joint_rot_b[:, 0], np.broadcast_to(quat.identity(), (clip.frames, 4)))
        # continuous signs: consecutive quaternions in one hemisphere
        assert (np.sum(b.joint_rot_b[1:] * b.joint_rot_b[:-1], axis=-1) >= 0).all()


def test_fk_of_loaded_clip_equals_fk_of_original(tmp_path, asset, device):
    clip = two_character_clip()
    back = load_clip(save_clip(clip, tmp_path / "pair.usda", asset=asset))
    # FK runs in float32 on device: one float32 step is 1.2e-7 m near the origin but 6e-5 m at bob's 700 m
    for a, b, atol in zip(clip.characters, back.characters, (5e-6, 1e-4)):
        pos_a, rot_a = body_transforms(a, device)
        pos_b, rot_b = body_transforms(b, device)
        np.testing.assert_allclose(pos_b, pos_a, atol=atol, rtol=0)
        np.testing.assert_allclose(np.abs(np.sum(rot_a * rot_b, axis=-1)), 1.0, atol=1e-5)


def test_float64_root_is_used_only_where_it_matches_the_float32_translation(tmp_path, asset):
    clip = two_character_clip()
    out = save_clip(clip, tmp_path / "pair.usda", asset=asset)
    tr_path = Sdf.Path("/Clip/bob/Animation.translations")

    written = {}

    def move_root_at_frame_3(layer):  # what a DCC edit of the animation looks like: our attribute is left stale
        tr = np.array(layer.QueryTimeSample(tr_path, 3.0), np.float32)
        tr[0] += np.float32(0.25)
        written["root"] = tr[0].astype(np.float64)
        layer.SetTimeSample(tr_path, 3.0, Vt.Vec3fArray.FromNumpy(tr))

    edit_layer(out, move_root_at_frame_3)
    bob_in, bob = clip.characters[1], load_clip(out).characters[1]
    np.testing.assert_array_equal(bob.root_pos_w[3], written["root"])
    others = np.arange(clip.frames) != 3
    np.testing.assert_allclose(bob.root_pos_w[others], bob_in.root_pos_w[others], atol=1e-9, rtol=0)

    # without the float64 attribute, float32 alone is 1e-5-ish off this far out: the attribute is what keeps it
    edit_layer(out, lambda layer: layer.GetPrimAtPath("/Clip/bob/Animation").RemoveProperty(
        layer.GetPropertyAtPath(f"/Clip/bob/Animation.{ROOT_POSITION_ATTR}")))
    err = np.abs(load_clip(out).characters[1].root_pos_w[others] - bob_in.root_pos_w[others]).max()
    assert 1e-6 < err < 1e-4


def test_ten_thousand_frames_save_in_seconds(tmp_path, asset):
    rng = np.random.default_rng(123)
    clip = Clip(60.0, [random_motion(rng, "long", 10_000)])
    t0 = time.perf_counter()
    out = save_clip(clip, tmp_path / "long.usdc", asset=asset)
    saved_s = time.perf_counter() - t0
    back = load_clip(out)
    assert back.frames == 10_000
    assert saved_s < 10.0, f"saving 10 000 frames took {saved_s:.1f} s"


# ------------------------------------------------------------------------------------------------------ metadata


def test_stage_metadata_and_layout(tmp_path, asset):
    clip = two_character_clip(frames=12)
    out = save_clip(clip, tmp_path / "pair.usda", asset=asset)
    stage = Usd.Stage.Open(str(out))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 30.0 and stage.GetFramesPerSecond() == 30.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 11.0)
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/Clip") and stage.GetDefaultPrim().IsA(UsdGeom.Xform)
    info = stage.GetRootLayer().customLayerData["warpclean"]
    assert info["formatVersion"] == 1 and info["name"] == "pair" and info["source"] == "/data/pair.bvh"
    assert json.loads(info["meta"]) == clip.meta
    assert not stage.GetPrimAtPath("/Clip/Props")
    assert not stage.GetCompositionErrors()

    for motion in clip.characters:
        prim = stage.GetPrimAtPath(f"/Clip/{motion.name}")
        refs = prim.GetPrimStack()[0].referenceList.prependedItems
        assert [(r.assetPath, r.primPath) for r in refs] == [("", Sdf.Path("/Characters/Humanoid"))]  # carried
        assert prim.IsA(UsdSkel.Root)  # from the asset
        skel = stage.GetPrimAtPath(f"/Clip/{motion.name}/Skeleton")
        assert skel.IsA(UsdSkel.Skeleton) and skel.HasAPI(UsdSkel.BindingAPI)
        assert list(UsdSkel.Skeleton(skel).GetJointsAttr().Get()) == HUMANOID.joint_paths
        anim = UsdSkel.BindingAPI(skel).GetAnimationSource()
        assert anim.GetPath() == Sdf.Path(f"/Clip/{motion.name}/Animation") and anim.IsA(UsdSkel.Animation)
        anim = UsdSkel.Animation(anim)
        assert list(anim.GetJointsAttr().Get()) == HUMANOID.joint_paths
        assert anim.GetRotationsAttr().GetTimeSamples() == [float(i) for i in range(12)]
        np.testing.assert_array_equal(np.array(anim.GetScalesAttr().Get()), 1.0)
        # USD's quatf is w x y z in its API: GetReal() is our w, GetImaginary() our x y z
        q = anim.GetRotationsAttr().Get(Usd.TimeCode(5))
        np.testing.assert_allclose(q[0].GetReal(), motion.root_rot_w[5, 3], atol=1e-7)
        np.testing.assert_allclose(tuple(q[4].GetImaginary()), motion.joint_rot_b[5, 4, :3], atol=1e-7)
        tr = np.array(anim.GetTranslationsAttr().Get(Usd.TimeCode(5)))
        np.testing.assert_allclose(tr[0], motion.root_pos_w[5], rtol=1e-7)
        np.testing.assert_allclose(tr[1:], HUMANOID.offsets[1:], atol=1e-7)

        # UsdSkel's own query composes the same joint-local rotations (in the skeleton's order)
        cache = UsdSkel.Cache()
        cache.Populate(UsdSkel.Root(prim), Usd.TraverseInstanceProxies())
        query = cache.GetSkelQuery(UsdSkel.Skeleton(skel))
        local = np.array(query.ComputeJointLocalTransforms(Usd.TimeCode(5)))  # row-vector matrices
        np.testing.assert_allclose(np.swapaxes(local[4, :3, :3], 0, 1), quat.to_matrix(motion.joint_rot_b[5, 4]),
                                   atol=1e-6)


def test_clip_from_another_tool(tmp_path):
    """Centimetres, a rotated and moved parent Xform, animation joints in another order, binding on the SkelRoot."""
    rng = np.random.default_rng(123)
    motion = random_motion(rng, "Dancer", 6)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(50)
    stage.SetStartTimeCode(10)
    stage.SetEndTimeCode(15)
    world = UsdGeom.Xform.Define(stage, "/World")
    world.AddTranslateOp().Set(Gf.Vec3d(100.0, 200.0, 0.0))  # cm
    world.AddRotateZOp().Set(90.0)
    root = UsdSkel.Root.Define(stage, "/World/Dancer")
    skel = UsdSkel.Skeleton.Define(stage, "/World/Dancer/Rig")
    skel.CreateJointsAttr(HUMANOID.joint_paths)
    anim = UsdSkel.Animation.Define(stage, "/World/Dancer/Rig/Take")
    order = rng.permutation(NB)
    anim.CreateJointsAttr([HUMANOID.joint_paths[i] for i in order])
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    for i in range(6):
        tr = HUMANOID.offsets * 100.0
        tr[0] = motion.root_pos_w[i] * 100.0
        rot = motion.joint_rot_b[i].copy()
        rot[0] = motion.root_rot_w[i]
        anim.GetTranslationsAttr().Set(Vt.Vec3fArray.FromNumpy(tr[order].astype(np.float32)), 10 + i)
        anim.GetRotationsAttr().Set(Vt.QuatfArray.FromNumpy(rot[order].astype(np.float32)), 10 + i)
    out = tmp_path / "other.usda"
    stage.GetRootLayer().Export(str(out))

    clip = load_clip(out)
    assert clip.fps == 50.0 and clip.frames == 6 and [c.name for c in clip.characters] == ["Dancer"]
    assert clip.start_time_code == 10.0
    assert clip.asset is None  # the skeleton is defined in the clip itself: warpclean's humanoid is simulated
    rz = quat.from_axis_angle([0.0, 0.0, 1.0], np.pi / 2)
    expected = CharacterMotion("Dancer", quat.rotate(rz, motion.root_pos_w) + (1.0, 2.0, 0.0),
                               quat.mul(rz, motion.root_rot_w), motion.joint_rot_b)
    got, want = body_transforms(clip.characters[0]), body_transforms(expected)
    np.testing.assert_allclose(got[0], want[0], atol=1e-5, rtol=0)
    np.testing.assert_allclose(np.abs(np.sum(got[1] * want[1], axis=-1)), 1.0, atol=1e-5)


def test_samples_a_sparse_writer_leaves_out(tmp_path, asset):
    """Blender's exporter drops samples that repeat the one before (a held pose, a still tail): USD's value there is
    unambiguous, so the clip loads as written in full; a gap between different samples is still refused."""
    rng = np.random.default_rng(123)
    motion = random_motion(rng, "solo", 10)
    for arr in (motion.root_pos_w, motion.root_rot_w, motion.joint_rot_b):
        arr[3:6] = arr[3]  # held over frames 3..5
        arr[7:] = arr[7]  # still from frame 7
    full = save_clip(Clip(24.0, [motion], name="solo"), tmp_path / "full.usda", asset=asset)

    def drop(frames):
        def edit(layer):
            for attr in ("translations", "rotations"):
                for t in frames:
                    layer.EraseTimeSample(Sdf.Path(f"/Clip/solo/Animation.{attr}"), float(t))
        return edit

    a, b = load_clip(full), load_clip(_edit_copy(full, tmp_path / "sparse.usda", drop([4, 8, 9])))
    assert b.frames == a.frames == 10
    for got, want in zip((b.characters[0].root_pos_w, b.characters[0].root_rot_w, b.characters[0].joint_rot_b),
                         (a.characters[0].root_pos_w, a.characters[0].root_rot_w, a.characters[0].joint_rot_b)):
        np.testing.assert_array_equal(got, want)
    with pytest.raises(InputError, match="missing translations sample at time code 4, between different samples "
                                         "at 3 and 6"):
        load_clip(_edit_copy(full, tmp_path / "gap.usda", drop([4, 5])))


def test_public_api_exports():
    assert warpclean.load_clip is load_clip and warpclean.save_clip is save_clip
    assert {"load_clip", "save_clip"} <= set(warpclean.__all__)


# ----------------------------------------------------------------------------------------------------- bad output


def test_existing_output_is_refused_without_force(tmp_path, asset):
    out = tmp_path / "pair.usda"
    out.write_text("keep me")
    before = snapshot(tmp_path)
    with pytest.raises(InputError, match="output exists"):
        save_clip(two_character_clip(), out, asset=asset)
    assert snapshot(tmp_path) == before
    save_clip(two_character_clip(), out, force=True, asset=asset)
    assert len(load_clip(out).characters) == 2 and [p.name for p in tmp_path.iterdir()] == ["pair.usda"]


@pytest.mark.parametrize("case", ["nan", "bad_suffix", "missing_asset", "bad_name"])
def test_bad_save_writes_nothing(tmp_path, asset, case):
    clip, out, kwargs = two_character_clip(), tmp_path / "pair.usda", {"asset": asset}
    if case == "nan":
        clip.characters[1].root_pos_w[4, 2] = np.nan
    elif case == "bad_name":
        clip.characters[0].name = "my dancer"
    elif case == "bad_suffix":
        out = tmp_path / "pair.json"
    else:
        kwargs["asset"] = tmp_path / "nowhere.usda"
    with pytest.raises(InputError):
        save_clip(clip, out, **kwargs)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------------------------------ bad input


def _write(path: Path, data) -> Path:
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


def _set_sample(attr: str, frame: float, fn):
    def edit(layer):
        path = Sdf.Path(f"/Clip/solo/Animation.{attr}")
        value = np.array(layer.QueryTimeSample(path, frame))
        fn(value)
        cls = Vt.QuatfArray if attr == "rotations" else Vt.Vec3fArray
        layer.SetTimeSample(path, frame, cls.FromNumpy(value.astype(np.float32)))
    return edit


def _foreign_skeleton(tmp_path: Path):
    joints = ["hips"] + HUMANOID.joint_paths[1:3]
    return author_skeleton_asset(tmp_path / "foreign.usda", joints)


BAD_INPUTS = {
    # name: (how to make the file from a good saved clip, words in the message)
    "missing": (lambda p, t: t / "nope.usda", "file not found"),
    "folder": (lambda p, t: (t / "dir.usda").mkdir() or t / "dir.usda", "not a file"),
    "not_usd": (lambda p, t: _write(t / "junk.usda", "this is not USD\n"), "not a readable USD layer"),
    "json": (lambda p, t: _write(t / "clip.json", '{"Frames": []}'), "not a readable USD layer"),
    "truncated_usda": (lambda p, t: _write(t / "cut.usda", p.read_text()[: len(p.read_text()) // 2]),
                       "not a readable USD layer"),
    "truncated_usdc": (lambda p, t: _write(t / "cut.usdc", _usdc_bytes(p)[: len(_usdc_bytes(p)) // 2]), "not a readable USD layer"),
    "no_characters": (lambda p, t: _export_empty_clip(t / "empty.usda"), "no characters"),
    "unresolved_asset_foreign_joints": (lambda p, t: _edit_copy(p, t / "lost.usda", _lost_foreign(t / "gone.usda")),
                                        "character asset '.*gone.usda' not found, and warpclean's humanoid cannot "
                                        r"stand in: .*has joints it lacks \['hips'\]"),
    "foreign_skeleton": (lambda p, t: _edit_copy(p, t / "foreign_clip.usda", _point_asset_to(_foreign_skeleton(t))),
                         "skeleton does not match warpclean's humanoid: .* has 3 joints, expected 15"),
    "missing_samples": (lambda p, t: _edit_copy(p, t / "gap.usda", lambda layer: layer.EraseTimeSample(
        Sdf.Path("/Clip/solo/Animation.rotations"), 3.0)), "missing rotations sample at time code 3"),
    "short_sample": (lambda p, t: _edit_copy(p, t / "short.usda", lambda layer: layer.SetTimeSample(
        Sdf.Path("/Clip/solo/Animation.rotations"), 2.0, Vt.QuatfArray(3))), r"rotations at time code 2 have shape"),
    "nan": (lambda p, t: _edit_copy(p, t / "nan.usda", _set_sample("rotations", 5.0, lambda v: v.__setitem__(
        (7, 1), np.nan))), "non-finite rotations at time code 5"),
    "not_unit": (lambda p, t: _edit_copy(p, t / "long.usda", _set_sample("rotations", 1.0, lambda v: v.__imul__(
        2.0))), "not unit quaternions"),
    "bone_lengths": (lambda p, t: _edit_copy(p, t / "bones.usda", _set_sample("translations", 0.0, lambda v: v.__setitem__(
        (10, 2), -0.3))), "'pelvis/right_thigh/right_shin' translation differs"),
    "far_root": (lambda p, t: _edit_copy(p, t / "far.usda", _set_sample(
        "translations", 2.0, lambda v: v.__setitem__((0, 0), 3.0e7))), "root 3e.07 m from the origin at frame 2"),
    "zero_frames": (lambda p, t: _edit_copy(p, t / "zero.usda", lambda layer: setattr(layer, "endTimeCode", -1.0)),
                    "zero frames"),
    "fps_low": (lambda p, t: _edit_copy(p, t / "slow.usda", lambda layer: setattr(layer, "timeCodesPerSecond", 0.5)),
                r"fps 0.5 .* outside \(1, 1000\]"),
    "fps_high": (lambda p, t: _edit_copy(p, t / "fast.usda", lambda layer: setattr(layer, "timeCodesPerSecond", 2000)),
                 r"fps 2000 .* outside \(1, 1000\]"),
}


def _usdc_bytes(usda: Path) -> bytes:
    layer = Sdf.Layer.FindOrOpen(str(usda))
    out = usda.with_name("tmp_full.usdc")
    layer.Export(str(out))
    data = out.read_bytes()
    out.unlink()
    return data


def _export_empty_clip(path: Path) -> Path:
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Clip").GetPrim())
    UsdGeom.Xform.Define(stage, "/Clip/alice")
    stage.GetRootLayer().Export(str(path))
    return path


def _point_asset_to(new_asset: Path):
    def edit(layer):
        spec = layer.GetPrimAtPath("/Clip/solo")
        spec.referenceList.ClearEdits()
        spec.referenceList.Prepend(Sdf.Reference(str(new_asset)))
    return edit


def _lost_foreign(new_asset: Path):
    """An older clip's reference that does not resolve, and an animation of another skeleton (its root renamed)."""
    def edit(layer):
        _point_asset_to(new_asset)(layer)
        attr = layer.GetAttributeAtPath("/Clip/solo/Animation.joints")
        attr.default = ["hips"] + list(attr.default)[1:]
    return edit


def _edit_copy(src: Path, dst: Path, edit) -> Path:
    dst.write_bytes(src.read_bytes())
    edit_layer(dst, edit)
    return dst


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_is_refused_with_one_line(tmp_path, saved, case):
    make, words = BAD_INPUTS[case]
    bad = make(saved, tmp_path)
    before = snapshot(tmp_path)
    with pytest.raises(InputError, match=words) as err:
        load_clip(bad)
    message = str(err.value)
    assert message.startswith(f"{bad}: ") and "\n" not in message
    assert snapshot(tmp_path) == before  # input unchanged, nothing written


def test_cut_keeps_the_frames_of_every_character_and_prop_and_moves_the_time_code():
    from warpclean.clip import Prop

    rng = np.random.default_rng(9)
    ball = Prop("ball", 0.11, 0.43, rng.normal(size=(30, 3)), quat.identity((30,)))
    clip = Clip(30.0, [random_motion(rng, "a", 30), random_motion(rng, "b", 30)], props=[ball], start_time_code=4.0)
    cut = clip.cut(5, 12)
    assert cut.frames == 7 and cut.props[0].frames == 7 and cut.start_time_code == 9.0
    np.testing.assert_array_equal(cut.characters[1].joint_rot_b, clip.characters[1].joint_rot_b[5:12])
    np.testing.assert_array_equal(cut.props[0].pos_w, ball.pos_w[5:12])
    cut.characters[0].root_pos_w[:] = 0.0  # a copy: the clip it came from keeps its frames
    assert np.abs(clip.characters[0].root_pos_w[5:12]).sum() > 0
    tail = clip.cut(20, None)
    assert tail.frames == 10 and tail.start_time_code == 24.0 and clip.cut(None, None).frames == 30
