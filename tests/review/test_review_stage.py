"""The review stage: layout, colours, metrics, camera; USD validators; UsdSkel's own skinning against our FK; the
animations read back; Blender opens it; bad input."""

from __future__ import annotations

import json
import os
import re
import subprocess
import textwrap

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation

from warpclean import HUMANOID, quat
from warpclean.analysis.artifacts import analyze
from warpclean.cli import main
from warpclean.clip import Clip
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.errors import InputError
from warpclean.io.usd_clip import load_clip, save_clip
from warpclean.kinematics import body_transforms
from warpclean.review.colors import RAW_COLORS, REFINED_COLORS
from warpclean.review.stage import read_review_stage, write_review_stage

NB = HUMANOID.body_count


@pytest.fixture(scope="module")
def pair():
    """The demo as raw, and the demo without its artifacts as 'refined' (no training needed)."""
    raw = make_demo_clip()
    refined = make_demo_clip(DemoConfig(float_height=0.0, slide_distance=0.0, arm_into_chest=False))
    refined.name = "demo_refined"
    return raw, refined


@pytest.fixture(scope="module")
def reports(pair):
    return analyze(pair[0], "cpu"), analyze(pair[1], "cpu")


def two_characters(clip: Clip, dy: float = 1.0) -> Clip:
    out = clip.copy()
    other = out.characters[0].copy()
    other.name = "Partner"
    other.root_pos_w = other.root_pos_w + [0.0, dy, 0.0]
    out.characters.append(other)
    return out.validate()


def validation_errors(stage: Usd.Stage) -> list[str]:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 20
    return [f"{e.GetName()}: {e.GetMessage()}" for e in UsdValidation.ValidationContext(validators).Validate(stage)]


def _color(prim) -> tuple:
    return tuple(round(float(x), 4) for x in UsdGeom.Gprim(prim).GetDisplayColorAttr().Get()[0])


def test_stage_layout_colours_metrics_and_camera(tmp_path, pair, reports):
    raw, refined = pair
    path = write_review_stage(raw, refined, tmp_path / "review.usda", reports=reports)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == raw.fps == stage.GetFramesPerSecond()
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, raw.frames - 1)
    assert stage.GetDefaultPrim().GetPath() == "/Review"
    for role, group, palette, rep in (("raw", "Raw", RAW_COLORS, reports[0]),
                                      ("refined", "Refined", REFINED_COLORS, reports[1])):
        char = stage.GetPrimAtPath(f"/Review/{group}/Performer_{role}")
        assert char.IsA(UsdSkel.Root)  # the referenced character asset
        anim = UsdSkel.BindingAPI(char.GetChild("Skeleton")).GetAnimationSource()
        assert anim and anim.IsA(UsdSkel.Animation)
        # every shape animated through its body, in the role's colour, as the right gprim
        shapes = [p for p in Usd.PrimRange(stage.GetPrimAtPath(f"/Review/{group}/Performer_{role}_shapes"))
                  if p.IsA(UsdGeom.Gprim)]
        assert len(shapes) == len(HUMANOID.shapes)
        kinds = {p.GetName(): p.GetTypeName() for p in shapes}
        assert kinds["pelvis"] == "Sphere" and kinds["left_thigh"] == "Capsule" and kinds["left_foot"] == "Cube"
        assert {_color(p) for p in shapes} == {tuple(round(c, 4) for c in palette[0])}
        body = stage.GetPrimAtPath(f"/Review/{group}/Performer_{role}_shapes/right_hand")
        assert len(UsdGeom.Xformable(body).GetOrderedXformOps()[0].GetAttr().GetTimeSamples()) == raw.frames
        # per-frame metrics, as the analysis has them
        pen = char.GetAttribute("warpclean:penetration_m")
        assert len(pen.GetTimeSamples()) == raw.frames
        f = int(np.argmax(rep.self_penetration_m[:, 0]))
        assert pen.Get(f) == pytest.approx(rep.self_penetration_m[f, 0], abs=1e-6)
        assert char.GetAttribute("warpclean:lowestPoint_m").Get(5) == pytest.approx(rep.lowest_point_m[5, 0],
                                                                                      abs=1e-6)
        assert list(char.GetAttribute("warpclean:feet").Get()) == ["right_foot", "left_foot"]
        contact = np.array([list(char.GetAttribute("warpclean:footContact").Get(t)) for t in range(raw.frames)])
        np.testing.assert_array_equal(contact, rep.foot_stance.astype(int))
        speed = np.array([list(char.GetAttribute("warpclean:footSpeed_m_s").Get(t)) for t in range(raw.frames)])
        np.testing.assert_allclose(speed, rep.foot_speed_m_s, atol=1e-5)
    # the worst penetration frames: the raw clip's hand-in-chest, none for the refined one
    raw_char = stage.GetPrimAtPath("/Review/Raw/Performer_raw")
    worst = list(raw_char.GetAttribute("warpclean:worstPenetrationFrames").Get())
    lo, hi = raw.meta["artifacts"]["arm_into_chest"]["frames"]
    assert worst and lo <= worst[0] <= hi and worst[0] == int(np.argmax(reports[0].self_penetration_m[:, 0]))
    assert "hand" in raw_char.GetAttribute("warpclean:worstPenetrationPairs").Get()[0]
    assert list(stage.GetPrimAtPath("/Review/Refined/Performer_refined")
                .GetAttribute("warpclean:worstPenetrationFrames").Get()) == []
    info = stage.GetRootLayer().customLayerData["warpclean"]
    assert info["kind"] == "review" and list(info["worstPenetrationFrames"]["raw"]["Performer"]) == worst
    # the camera follows the pelvis: it moves with it and keeps it in front (USD cameras look down -Z)
    cam = stage.GetPrimAtPath("/Review/Camera")
    assert cam.IsA(UsdGeom.Camera)
    cache = UsdGeom.XformCache()
    pelvis, _ = body_transforms(raw.characters[0], "cpu")
    eyes = []
    for t in (0, raw.frames - 1):
        cache.SetTime(Usd.TimeCode(t))
        m = np.array(cache.GetLocalToWorldTransform(cam))
        eye, look = m[3, :3], -m[2, :3]
        to_pelvis = pelvis[t, 0] - eye
        assert np.dot(look, to_pelvis) / np.linalg.norm(to_pelvis) > 0.98
        eyes.append(eye)
    assert np.linalg.norm(eyes[1] - eyes[0]) > 0.05  # the demo steps forward; the camera goes along


@pytest.mark.parametrize("layout", ["overlay", "side"])
def test_validators_skinning_and_read_back(tmp_path, pair, reports, layout):
    raw, refined = pair
    path = write_review_stage(raw, refined, tmp_path / f"review_{layout}.usda", layout=layout, reports=reports)
    stage = Usd.Stage.Open(str(path))
    assert not validation_errors(stage)
    # UsdSkel's own skinning transforms, composed with the bind pose and the skeleton's place in the stage, are
    # our forward kinematics (plus the side offset)
    cache = UsdSkel.Cache()
    offset = np.zeros(3)
    for role, group, clip in (("raw", "Raw", raw), ("refined", "Refined", refined)):
        root = UsdSkel.Root(stage.GetPrimAtPath(f"/Review/{group}/Performer_{role}"))
        cache.Populate(root, Usd.PrimDefaultPredicate)
        skel = UsdSkel.Skeleton(root.GetPrim().GetChild("Skeleton"))
        query = cache.GetSkelQuery(skel)
        bind = [np.array(m) for m in skel.GetBindTransformsAttr().Get()]
        pos, rot = body_transforms(clip.characters[0], "cpu")
        xf = UsdGeom.XformCache()
        if role == "refined" and layout == "side":
            offset = np.array(UsdGeom.Xformable(stage.GetPrimAtPath("/Review/Refined")).ComputeLocalToWorldTransform(
                0))[3, :3]
            assert offset[1] > 1.0 and offset[0] == offset[2] == 0.0
        for t in (0, 40, clip.frames - 1):
            skin = [np.array(m) for m in query.ComputeSkinningTransforms(Usd.TimeCode(t))]
            xf.SetTime(Usd.TimeCode(t))
            to_world = np.array(xf.GetLocalToWorldTransform(skel.GetPrim()))
            world = np.array([bind[j] @ skin[j] @ to_world for j in range(NB)])  # Gf: row vectors
            np.testing.assert_allclose(world[:, 3, :3], pos[t] + offset, atol=1e-5)
            r = np.swapaxes(world[:, :3, :3], 1, 2)
            assert quat.angle(quat.mul(quat.conj(quat.from_matrix(r)), rot[t])).max() < 1e-5
            # the shapes' bodies sit there too
            for b in (0, 5, 14):
                body = stage.GetPrimAtPath(f"/Review/{group}/Performer_{role}_shapes/{HUMANOID.body_names[b]}")
                np.testing.assert_allclose(np.array(xf.GetLocalToWorldTransform(body))[3, :3], pos[t, b] + offset,
                                           atol=1e-5)
    # the animations read back equal the clips they came from
    got_raw, got_ref = read_review_stage(path)
    for want, got in ((raw, got_raw), (refined, got_ref)):
        assert got.fps == want.fps and got.frames == want.frames
        a, b = want.characters[0], got.characters[0]
        assert b.name == a.name
        np.testing.assert_allclose(b.root_pos_w, a.root_pos_w, atol=1e-9)
        assert quat.angle(quat.mul(quat.conj(a.root_rot_w), b.root_rot_w)).max() < 1e-6
        assert quat.angle(quat.mul(quat.conj(a.joint_rot_b), b.joint_rot_b)).max() < 1e-6
    if layout == "side":  # beside each other: the refined shapes never reach into the raw ones
        ys = {}
        for role, group in (("raw", "Raw"), ("refined", "Refined")):
            bbox = UsdGeom.BBoxCache(Usd.TimeCode(60), ["default"])
            ys[role] = bbox.ComputeWorldBound(stage.GetPrimAtPath(f"/Review/{group}/Performer_{role}_shapes")
                                              ).ComputeAlignedRange()
        assert ys["refined"].GetMin()[1] > ys["raw"].GetMax()[1]


def test_a_clip_passes_the_validators(tmp_path, pair):
    assert not validation_errors(Usd.Stage.Open(str(save_clip(pair[0], tmp_path / "clip.usda"))))
    assert validation_errors(Usd.Stage.CreateInMemory())  # they do find things


def test_two_characters_one_shade_each(tmp_path, pair):
    raw2, ref2 = two_characters(pair[0]), two_characters(pair[1])
    path = write_review_stage(raw2, ref2, tmp_path / "two.usda", device="cpu")
    stage = Usd.Stage.Open(str(path))
    colors = {}
    for role, group in (("raw", "Raw"), ("refined", "Refined")):
        for name in ("Performer", "Partner"):
            colors[role, name] = _color(stage.GetPrimAtPath(f"/Review/{group}/{name}_{role}_shapes/torso/torso"))
            assert stage.GetPrimAtPath(f"/Review/{group}/{name}_{role}").GetAttribute("warpclean:penetration_m")
    assert len(set(colors.values())) == 4
    assert colors["raw", "Performer"] == tuple(round(c, 4) for c in RAW_COLORS[0])
    assert colors["refined", "Partner"] == tuple(round(c, 4) for c in REFINED_COLORS[1])
    got_raw, got_ref = read_review_stage(path)
    assert [m.name for m in got_raw.characters] == ["Performer", "Partner"] == [m.name for m in got_ref.characters]
    assert not validation_errors(stage)


def test_bad_input_writes_nothing(tmp_path, pair, reports):
    raw, refined = pair
    out = tmp_path / "r.usda"
    short = refined.copy()
    for m in short.characters:
        m.root_pos_w, m.root_rot_w, m.joint_rot_b = m.root_pos_w[:50], m.root_rot_w[:50], m.joint_rot_b[:50]
    with pytest.raises(InputError, match="raw has 120 frames, refined 50"):
        write_review_stage(raw, short, out, reports=reports)
    with pytest.raises(InputError, match="layout"):
        write_review_stage(raw, refined, out, layout="stacked", reports=reports)
    with pytest.raises(InputError, match="must end in"):
        write_review_stage(raw, refined, tmp_path / "r.txt", reports=reports)
    assert not out.exists() and not list(tmp_path.iterdir())
    out.write_text("keep")
    with pytest.raises(InputError, match="exists"):
        write_review_stage(raw, refined, out, reports=reports)
    assert out.read_text() == "keep"
    with pytest.raises(InputError, match="not a warpclean review stage"):
        read_review_stage(save_clip(raw, tmp_path / "plain.usda"))


def test_cli_review(tmp_path, pair, capsys):
    raw_p, ref_p = save_clip(pair[0], tmp_path / "raw.usda"), save_clip(pair[1], tmp_path / "refined.usda")
    out = tmp_path / "review.usda"
    assert main(["review", str(raw_p), str(ref_p), "-o", str(out), "--layout", "side", "--device", "cpu"]) == 0
    assert "layout side" in capsys.readouterr().out
    got_raw, _ = read_review_stage(out)
    assert got_raw.frames == pair[0].frames
    assert main(["review", str(raw_p), str(ref_p), "-o", str(out)]) == 2  # exists
    assert "exists" in capsys.readouterr().err
    assert main(["review", str(raw_p), str(tmp_path / "missing.usda"), "-o", str(tmp_path / "x.usda")]) == 2
    assert "missing.usda: file not found" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------------- Blender

BPY_PYTHON = os.environ.get("WARPCLEAN_BPY_PYTHON")
CHECK_FRAMES = (0, 12, 29)
BLENDER_SCRIPT = textwrap.dedent("""
    import json, sys
    import bpy

    stage, out, frames = sys.argv[-3], sys.argv[-2], json.loads(sys.argv[-1])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = {"import": sorted(bpy.ops.wm.usd_import(filepath=stage))}
    scene = bpy.context.scene
    result.update(frame_start=scene.frame_start, frame_end=scene.frame_end, armatures=[], bodies={},
                  cameras=[o.name for o in bpy.data.objects if o.type == "CAMERA"],
                  meshes=sum(o.type == "MESH" for o in bpy.data.objects))
    for f in frames:
        scene.frame_set(f)
        for obj in bpy.data.objects:
            if obj.parent is not None and obj.parent.name.endswith("_shapes"):
                key = obj.parent.name + "/" + obj.name.split(".")[0]
                result["bodies"].setdefault(key, {})[f] = list(obj.matrix_world.translation)
    for obj in bpy.data.objects:
        if obj.type != "ARMATURE":
            continue
        heads = {}
        for f in frames:
            scene.frame_set(f)
            heads[f] = {b.name: list(obj.matrix_world @ b.head) for b in obj.pose.bones}
        result["armatures"].append({"parent": obj.parent.name if obj.parent else None,
                                    "action": bool(obj.animation_data and obj.animation_data.action),
                                    "heads": heads})
    with open(out, "w") as f:
        json.dump(result, f)
""")


@pytest.mark.skipif(not BPY_PYTHON, reason="WARPCLEAN_BPY_PYTHON is not set (make the venv with .ci/setup_bpy.sh "
                                           "VENV and set it to VENV/bin/python)")
def test_review_stage_opens_in_blender(tmp_path):
    raw = make_demo_clip(DemoConfig(seconds=1.0))
    refined = make_demo_clip(DemoConfig(seconds=1.0, float_height=0.0, slide_distance=0.0, arm_into_chest=False))
    path = write_review_stage(raw, refined, tmp_path / "review.usda", layout="side", device="cpu")
    stage = Usd.Stage.Open(str(path))
    offset = np.array([0.0, stage.GetRootLayer().customLayerData["warpclean"]["sideOffset_m"], 0.0])
    script, out = tmp_path / "blender_inspect_review.py", tmp_path / "blender.json"
    script.write_text(BLENDER_SCRIPT)
    proc = subprocess.run([BPY_PYTHON, str(script), "--", str(path), str(out), json.dumps(CHECK_FRAMES)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and out.exists(), f"Blender failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    got = json.loads(out.read_text())
    assert got["import"] == ["FINISHED"] and got["cameras"] == ["Camera"]
    assert got["frame_start"] <= 0 and got["frame_end"] >= raw.frames - 1  # over the clip's frames
    assert got["meshes"] >= 2 * len(HUMANOID.shapes)
    arms = {a["parent"]: a for a in got["armatures"]}
    assert set(arms) == {"Performer_raw", "Performer_refined"}
    for role, clip, shift in (("raw", raw, np.zeros(3)), ("refined", refined, offset)):
        pos, _ = body_transforms(clip.characters[0], "cpu")
        arm = arms[f"Performer_{role}"]
        assert arm["action"]
        for f in CHECK_FRAMES:  # in metres, animated: bone heads and shape bodies follow our FK every frame
            heads = np.array([arm["heads"][str(f)][n] for n in HUMANOID.body_names])
            assert np.abs(heads - (pos[f] + shift)).max() < 1e-3, (role, f)
            bodies = np.array([got["bodies"][f"Performer_{role}_shapes/{n}"][str(f)] for n in HUMANOID.body_names])
            assert np.abs(bodies - (pos[f] + shift)).max() < 1e-3, (role, f)
        assert np.abs(pos[CHECK_FRAMES[-1]] - pos[0]).max() > 0.05  # it does move between the frames checked


def test_load_clip_names_review_characters(tmp_path, pair, reports):
    path = write_review_stage(*pair, tmp_path / "review.usda", reports=reports)
    names = sorted(m.name for m in load_clip(path).characters)
    assert names == ["Performer_raw", "Performer_refined"]
    assert re.search(r"warpclean:footSpeed_m_s", path.read_text())
