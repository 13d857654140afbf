"""Importing a UsdSkel animation of a foreign skeleton: the same clip as the equivalent BVH, USD's own joint
transforms, bad input, our own clips, and the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, UsdUtils, Vt
from test_retarget import NAMES, foreign_bvh, our_motion

from warpclean import quat
from warpclean.cli import main
from warpclean.errors import InputError
from warpclean.io.bvh import BvhMotion, format_bvh
from warpclean.io.importers import import_motion
from warpclean.io.usd_clip import load_clip, save_clip
from warpclean.io.usd_skel import read_usd_skel
from warpclean.kinematics import body_transforms

PREFIX = "mixamorig_"  # Blender's USD export turns Mixamo's "mixamorig:" into "mixamorig_"
# the skeleton prim's placement under /World: translate (cm), yaw about the stage's up (Y), uniform scale
X_T, X_YAW, X_SCALE = np.array([40.0, 0.0, -25.0]), np.radians(30.0), 2.0
X_Q = quat.from_axis_angle([0.0, 1.0, 0.0], X_YAW)
DROPPED = ("Spine2", "LeftToeBase")  # not in the animation: their local rotation is identity in `foreign_bvh`


def _matrix(q: np.ndarray, t: np.ndarray) -> Gf.Matrix4d:
    m = Gf.Matrix4d(1.0).SetRotate(Gf.Quatd(float(q[3]), Gf.Vec3d(*map(float, q[:3]))))
    return m.SetTranslateOnly(Gf.Vec3d(*map(float, t)))


def _paths(bvh: BvhMotion) -> list[str]:
    out: list[str] = []
    for j in bvh.joints:
        out.append(j.name if j.parent < 0 else f"{out[j.parent]}/{j.name}")
    return out


def rest_rotations(bvh: BvhMotion) -> np.ndarray:
    """World rest rotations Wr_j [J, 4]: random joint orients on two thirds of the joints, identity elsewhere."""
    rng = np.random.default_rng(7)
    wr = quat.normalize(rng.normal(size=(len(bvh.joints), 4)))
    wr[::3] = quat.identity()
    return wr


def author_usd(bvh: BvhMotion, path: Path, start: float = 1001.0) -> Path:
    """`bvh`'s motion as a UsdSkel stage of its rig: Y up, centimetres, non-identity rest rotations, a moved,
    yawed and scaled skeleton prim, the animation's joints shuffled and two left out. World positions and joint
    frames (the BVH's zero-pose frames turned by the rest rotation) are the BVH's; only the authoring differs."""
    t = bvh.frames
    pos_w, rot_w = bvh.world_transforms()
    rest_p = bvh.rest_positions()
    wr = rest_rotations(bvh)
    u = quat.mul(rot_w, wr[None])  # the USD joints' world rotations
    parents = bvh.parents
    def inv_x(p):
        return quat.rotate(quat.conj(X_Q), p - X_T) / X_SCALE  # world -> skeleton space

    rest_q, rest_t = [], []
    anim_q, anim_t = np.zeros((t, len(parents), 4)), np.zeros((t, len(parents), 3))
    for j, p in enumerate(parents):
        if p < 0:
            rest_q.append(quat.mul(quat.conj(X_Q), wr[j]))
            rest_t.append(inv_x(rest_p[j]))
            anim_q[:, j] = quat.mul(quat.conj(X_Q)[None], u[:, j])
            anim_t[:, j] = inv_x(pos_w[:, j])
        else:
            rest_q.append(quat.mul(quat.conj(wr[p]), wr[j]))
            rest_t.append(quat.rotate(quat.conj(wr[p]), rest_p[j] - rest_p[p]) / X_SCALE)
            anim_q[:, j] = quat.mul(quat.conj(u[:, p]), u[:, j])
            anim_t[:, j] = quat.rotate(quat.conj(u[:, p]), pos_w[:, j] - pos_w[:, p]) / X_SCALE

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(round(bvh.fps))
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(start + t - 1)
    world = UsdGeom.Xform.Define(stage, "/World")
    world.AddTranslateOp().Set(Gf.Vec3d(*X_T))
    world.AddRotateYOp().Set(float(np.degrees(X_YAW)))
    world.AddScaleOp().Set(Gf.Vec3f(X_SCALE, X_SCALE, X_SCALE))
    UsdSkel.Root.Define(stage, "/World/Character")
    skel = UsdSkel.Skeleton.Define(stage, "/World/Character/Skeleton")
    joints = _paths(bvh)
    skel.CreateJointsAttr(joints)
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([_matrix(q, v) for q, v in zip(rest_q, rest_t)]))
    anim = UsdSkel.Animation.Define(stage, "/World/Character/Skeleton/Take")
    keep = [j for j, name in enumerate(bvh.names) if name[len(PREFIX):] not in DROPPED]
    order = list(np.random.default_rng(3).permutation(keep))
    anim.CreateJointsAttr([joints[j] for j in order])
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1.0, 1.0, 1.0)] * len(order)))
    for f in range(t):
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray.FromNumpy(anim_t[f, order].astype(np.float32)), start + f)
        anim.CreateRotationsAttr().Set(Vt.QuatfArray.FromNumpy(anim_q[f, order].astype(np.float32)), start + f)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    stage.GetRootLayer().Export(str(path))
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> tuple[Path, Path, BvhMotion]:
    """(foreign.usda, the same motion as foreign.bvh, its BvhMotion): a 40-frame walk at 30 fps, in cm, Y up."""
    folder = tmp_path_factory.mktemp("usd_skel")
    bvh = foreign_bvh(our_motion(40), prefix=PREFIX)
    bvh_path = folder / "foreign.bvh"
    bvh_path.write_text(format_bvh(bvh, decimals=8))
    return author_usd(bvh, folder / "foreign.usda"), bvh_path, bvh


def test_reader_bakes_rest_rotations_out(files):
    """Zero pose = the rest pose in world axes; joint world positions = what UsdSkel itself computes."""
    usd, _, bvh = files
    got = read_usd_skel(usd)
    assert got.fps == 30.0 and got.meters_per_unit == 0.01 and got.up_axis == "Y"
    assert got.time_codes == (1001.0, 1040.0) and got.motion.frames == 40
    assert got.motion.names == bvh.names and list(got.motion.parents) == list(bvh.parents)
    # rest offsets in world axes are the BVH's (X's rotation and scale taken into account)
    offsets = np.array([j.offset for j in got.motion.joints])
    np.testing.assert_allclose(offsets[1:], np.array([j.offset for j in bvh.joints])[1:], atol=1e-4)
    # world transforms: positions as UsdSkel computes them; rotations the BVH's (rest rotations baked out)
    pos, rot = got.motion.world_transforms()
    stage = Usd.Stage.Open(str(usd))
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Character/Skeleton")))
    for f in (0, 17, 39):
        time = Usd.TimeCode(1001 + f)
        xf = np.array(UsdGeom.Xformable(query.GetPrim()).ComputeLocalToWorldTransform(time))
        skel_space = np.array(query.ComputeJointSkelTransforms(time))
        world = skel_space @ xf
        np.testing.assert_allclose(pos[f], world[:, 3, :3], atol=1e-3)  # cm; float32 samples
    bvh_pos, bvh_rot = bvh.world_transforms()
    np.testing.assert_allclose(pos, bvh_pos, atol=1e-3)
    assert quat.angle(quat.mul(quat.conj(bvh_rot), rot)).max() < 1e-5


def test_usd_and_bvh_of_the_same_motion_import_alike(files):
    usd, bvh_path, _ = files
    a, b = import_motion(usd), import_motion(bvh_path)
    assert a.fps == b.fps == 30.0 and a.frames == b.frames == 40
    assert a.meta["importer"] == "usd_skel" and a.meta["joint_map"] == b.meta["joint_map"]
    assert a.meta["units_m"] == 0.01 and a.meta["usd_up_axis"] == "Y"
    assert any("metersPerUnit" in n for n in a.meta["notes"])
    ma, mb = a.characters[0], b.characters[0]
    np.testing.assert_allclose(ma.root_pos_w, mb.root_pos_w, atol=1e-4)
    (pa, ra), (pb, rb) = body_transforms(ma, "cpu"), body_transforms(mb, "cpu")
    np.testing.assert_allclose(pa, pb, atol=1e-4)
    assert quat.angle(quat.mul(quat.conj(rb), ra)).max() < 1e-4


@pytest.mark.parametrize("suffix", [".usdc", ".usdz"])
def test_binary_and_packaged_files(files, tmp_path, suffix):
    usd, _, _ = files
    out = tmp_path / f"foreign{suffix}"
    if suffix == ".usdz":
        assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(usd)), str(out))
    else:
        Sdf.Layer.FindOrOpen(str(usd)).Export(str(out))
    got, want = import_motion(out).characters[0], import_motion(usd).characters[0]
    np.testing.assert_allclose(got.root_pos_w, want.root_pos_w, atol=1e-9)


def test_units_map_trim_and_skeleton_choice(files, tmp_path):
    usd, _, _ = files
    clip = import_motion(usd, units="inch", start=5, end=25, skeleton="/World/Character/Skeleton")
    assert clip.frames == 20 and clip.meta["trim"] == [5, 25] and clip.meta["units_m"] == 0.0254
    assert clip.meta["units_given"] and not any("metersPerUnit" in n for n in clip.meta["notes"])
    mapped = import_motion(usd, joint_map={"torso": PREFIX + "Spine1"})
    assert mapped.meta["joint_map"]["torso"] == PREFIX + "Spine1"
    with pytest.raises(InputError, match="--skeleton '/World/Nope': no Skeleton prim"):
        import_motion(usd, skeleton="/World/Nope")


def test_a_hip_joint_below_a_static_root_gets_position_channels(files, tmp_path):
    """UE-style rigs: the motion sits on "pelvis" below a "root" joint at the origin."""
    usd = files[0]
    path = tmp_path / "rooted.usda"
    layer = Sdf.Layer.FindOrOpen(str(usd))
    stage = Usd.Stage.Open(layer)
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Character/Skeleton"))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Character/Skeleton/Take"))
    skel.GetJointsAttr().Set(["Root"] + ["Root/" + j for j in skel.GetJointsAttr().Get()])
    skel.GetRestTransformsAttr().Set(Vt.Matrix4dArray([Gf.Matrix4d(1.0)] + list(skel.GetRestTransformsAttr().Get())))
    anim.GetJointsAttr().Set(["Root/" + j for j in anim.GetJointsAttr().Get()])
    stage.GetRootLayer().Export(str(path))
    got = read_usd_skel(path).motion
    assert got.names[0] == "Root" and got.joints[0].channels[:3] == ["Xposition", "Yposition", "Zposition"]
    assert got.joints[1].channels[:3] == ["Xposition", "Yposition", "Zposition"]  # the animated hips
    assert len(got.joints[2].channels) == 3  # the rest: rotations only
    a, b = import_motion(path).characters[0], import_motion(usd).characters[0]
    np.testing.assert_allclose(a.root_pos_w, b.root_pos_w, atol=1e-4)


def test_bind_transforms_are_the_rest_pose_when_rest_transforms_hold_a_frame(files, tmp_path):
    """Blender 5.0's layout: bindTransforms = the armature's rest, restTransforms = the pose of the first exported
    frame. The zero pose must be the bind pose (else the retarget reads its axes and bone offsets off frame 0)."""
    usd, _, bvh = files
    stage = Usd.Stage.Open(str(usd))
    skel = _skel(stage)
    joints = list(skel.GetJointsAttr().Get())
    parents = UsdSkel.Topology(joints).GetParentIndices()
    rest = [np.array(m) for m in skel.GetRestTransformsAttr().Get()]
    bind = []
    for j, p in enumerate(parents):  # skeleton space, row vectors
        bind.append(rest[j] if p < 0 else rest[j] @ bind[p])
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(m.tolist()) for m in bind]))
    query = UsdSkel.Cache().GetSkelQuery(skel)
    skel.GetRestTransformsAttr().Set(query.ComputeJointLocalTransforms(Usd.TimeCode(1001)))
    assert not np.allclose(np.array(skel.GetRestTransformsAttr().Get()), np.array(rest), atol=1e-3)
    path = tmp_path / "blender_layout.usda"
    stage.GetRootLayer().Export(str(path))
    got = read_usd_skel(path).motion
    offsets = np.array([j.offset for j in got.joints])
    np.testing.assert_allclose(offsets[1:], np.array([j.offset for j in bvh.joints])[1:], atol=1e-4)
    a, b = import_motion(path).characters[0], import_motion(usd).characters[0]
    (pa, ra), (pb, rb) = body_transforms(a, "cpu"), body_transforms(b, "cpu")
    np.testing.assert_allclose(pa, pb, atol=1e-4)
    assert quat.angle(quat.mul(quat.conj(rb), ra)).max() < 1e-4


def test_our_skeleton_in_a_y_up_stage_is_turned_to_z_up(files, tmp_path):
    """Blender's export with axis conversion: our joints, rotateX -90 on the root prim, upAxis Y, centimetres."""
    clip = import_motion(files[1])
    save_clip(clip, tmp_path / "ours.usda")
    stage = Usd.Stage.Open(str(tmp_path / "ours.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdGeom.Xform(stage.GetPrimAtPath("/Clip"))
    root.AddRotateXOp().Set(-90.0)
    root.AddScaleOp().Set(Gf.Vec3f(100.0, 100.0, 100.0))
    stage.GetRootLayer().Export(str(tmp_path / "y_up.usda"))
    back = import_motion(tmp_path / "y_up.usda").characters[0]
    want = clip.characters[0]
    np.testing.assert_allclose(back.root_pos_w, want.root_pos_w, atol=1e-5)
    assert quat.angle(quat.mul(quat.conj(want.root_rot_w), back.root_rot_w)).max() < 1e-5


# ------------------------------------------------------------------------------------------------ bad input


def _edit(src: Path, dst: Path, edit) -> Path:
    stage = Usd.Stage.Open(str(src))
    edit(stage)
    stage.GetRootLayer().Export(str(dst))
    return dst


def _skel(stage) -> UsdSkel.Skeleton:
    return UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Character/Skeleton"))


def _anim(stage) -> UsdSkel.Animation:
    return UsdSkel.Animation(stage.GetPrimAtPath("/World/Character/Skeleton/Take"))


def _no_samples(stage):
    for attr in (_anim(stage).GetRotationsAttr(), _anim(stage).GetTranslationsAttr()):
        value = attr.Get(Usd.TimeCode(1001))
        attr.Clear()
        attr.Set(value)


def _nan(stage):
    attr = _anim(stage).GetRotationsAttr()
    value = np.array(attr.Get(Usd.TimeCode(1010)))
    value[3, 1] = np.nan
    attr.Set(Vt.QuatfArray.FromNumpy(value.astype(np.float32)), 1010)


def _no_left_leg(stage):
    skel = _skel(stage)  # the animation keeps the leg's joints: joints the skeleton lacks are ignored
    joints = list(skel.GetJointsAttr().Get())
    keep = [i for i, j in enumerate(joints) if "LeftUpLeg" not in j]
    skel.GetJointsAttr().Set([joints[i] for i in keep])
    skel.GetRestTransformsAttr().Set(Vt.Matrix4dArray([skel.GetRestTransformsAttr().Get()[i] for i in keep]))


BAD = {
    "missing": (lambda p, t: t / "nope.usda", "file not found"),
    "not_usd": (lambda p, t: (t / "junk.usda").write_text("this is not USD\n") and t / "junk.usda",
                "not a readable USD layer"),
    "no_skeleton": (lambda p, t: _edit(p, t / "noskel.usda", lambda s: s.RemovePrim("/World/Character")),
                    "no UsdSkel Skeleton in the file"),
    "no_animation": (lambda p, t: _edit(p, t / "noanim.usda", lambda s: UsdSkel.BindingAPI(
        _skel(s).GetPrim()).GetAnimationSourceRel().ClearTargets(True)), "no animation: no Skeleton is bound"),
    "no_samples": (lambda p, t: _edit(p, t / "pose.usda", _no_samples), "has no time samples"),
    "zero_frames": (lambda p, t: _edit(p, t / "zero.usda", lambda s: s.SetEndTimeCode(1000)), "zero frames"),
    "nan": (lambda p, t: _edit(p, t / "nan.usda", _nan), "non-finite rotations at time code 1010"),
    "no_left_leg": (lambda p, t: _edit(p, t / "oneleg.usda", _no_left_leg), "nothing for left_thigh"),
    "fps": (lambda p, t: _edit(p, t / "slow.usda", lambda s: s.SetTimeCodesPerSecond(0.5)), "fps 0.5"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_naming_the_file(files, tmp_path, case):
    make, words = BAD[case]
    bad = make(files[0], tmp_path)
    with pytest.raises(InputError, match=words) as err:
        import_motion(bad)
    message = str(err.value)
    assert message.startswith(f"{bad}: ") and "\n" not in message


# ------------------------------------------------------------------------------------------------ our clips, CLI


def test_our_own_clip_is_loaded_as_it_is(files, tmp_path):
    clip = import_motion(files[1])
    save_clip(clip, tmp_path / "ours.usda")
    back = import_motion(tmp_path / "ours.usda", start=2, end=12)
    assert back.frames == 10 and back.meta["own_skeleton"] and back.meta["trim"] == [2, 12]
    assert back.meta["importer"] == "usd_clip" and back.meta["source_meta"]["importer"] == "bvh"
    assert import_motion(tmp_path / "ours.usda").meta["importer"] == "bvh"  # untrimmed: provenance kept
    np.testing.assert_allclose(back.characters[0].root_pos_w, clip.characters[0].root_pos_w[2:12], atol=1e-6)
    with pytest.raises(InputError, match="--units and --map do not apply: this is a warpclean clip"):
        import_motion(tmp_path / "ours.usda", units="cm")


def test_cli_import_then_analyze(files, tmp_path, capsys):
    out = tmp_path / "out.usda"
    assert main(["import", str(files[0]), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "metersPerUnit" in printed and "wrote" in printed
    assert load_clip(out).characters[0].joint_rot_b.shape == (40, len(NAMES), 4)
    assert main(["analyze", str(out), "--device", "cpu"]) == 0
    # bad input: exit 2, one line naming the file, nothing written
    bad = _edit(files[0], tmp_path / "nan.usda", _nan)
    assert main(["import", str(bad), "-o", str(tmp_path / "bad_out.usda")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err
    assert not (tmp_path / "bad_out.usda").exists()
