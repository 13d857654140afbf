"""A saved clip opens in Blender (bpy as a Python module, in its own venv) as one animated armature per character.

`.ci/setup_bpy.sh VENV` makes that venv (bpy 5.0.1 needs Python 3.11 and numpy < 2, and carries its own USD);
`WARPCLEAN_BPY_PYTHON` names its python. Blender runs in a subprocess on a small clip, and reports what it built.
"""

from __future__ import annotations

import json
import os
import subprocess
import textwrap
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

from warpclean import HUMANOID, quat
from warpclean.clip import CharacterMotion, Clip
from warpclean.io.importers import import_motion
from warpclean.io.usd_clip import save_clip
from warpclean.kinematics import body_transforms

from test_usd_clip import asset  # noqa: F401  (fixture: the character asset, or its stand-in until it exists)

BPY_PYTHON = os.environ.get("WARPCLEAN_BPY_PYTHON")

pytestmark = pytest.mark.skipif(
    not BPY_PYTHON, reason="WARPCLEAN_BPY_PYTHON is not set (make the venv with .ci/setup_bpy.sh VENV and set it "
                           "to VENV/bin/python)")

FRAMES = 12
CHECK_FRAMES = (0, 5, FRAMES - 1)

# Runs inside Blender's Python: import the clip, then write what Blender made as JSON.
BLENDER_SCRIPT = textwrap.dedent("""
    import json, sys
    import bpy

    clip, out, frames = sys.argv[-3], sys.argv[-2], json.loads(sys.argv[-1])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = {"import": sorted(bpy.ops.wm.usd_import(filepath=clip))}
    scene = bpy.context.scene
    result.update(fps=scene.render.fps / scene.render.fps_base, frame_start=scene.frame_start,
                  frame_end=scene.frame_end, armatures=[], object_types={})
    for obj in bpy.data.objects:
        result["object_types"][obj.type] = result["object_types"].get(obj.type, 0) + 1
    for obj in bpy.data.objects:
        if obj.type != "ARMATURE":
            continue
        heads = {}
        for f in frames:
            scene.frame_set(f)
            heads[f] = {b.name: list(obj.matrix_world @ b.head) for b in obj.pose.bones}
        result["armatures"].append({
            "name": obj.name, "parent": obj.parent.name if obj.parent else None,
            "bones": [b.name for b in obj.data.bones],
            "action": bool(obj.animation_data and obj.animation_data.action), "heads": heads})
    with open(out, "w") as f:
        json.dump(result, f)
""")


def small_clip() -> Clip:
    rng = np.random.default_rng(123)

    def motion(name, x):
        joint = quat.from_rotvec(rng.normal(size=(FRAMES, HUMANOID.body_count, 3)) * 0.4)
        joint[:, 0] = quat.identity()
        root = rng.normal(size=(FRAMES, 3)) * 0.1 + (x, 0.0, 0.9)
        return CharacterMotion(name, root, quat.from_rotvec(rng.normal(size=(FRAMES, 3)) * 0.6), joint)

    return Clip(25.0, [motion("alice", 0.0), motion("bob", 2.0)], name="blender_check")


def run_blender(clip_path: Path, tmp_path: Path) -> dict:
    # not "inspect.py": the script's folder comes first on sys.path, and bpy imports the stdlib's inspect
    script, out = tmp_path / "blender_inspect_clip.py", tmp_path / "blender.json"
    script.write_text(BLENDER_SCRIPT)
    proc = subprocess.run([BPY_PYTHON, str(script), "--", str(clip_path), str(out), json.dumps(CHECK_FRAMES)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and out.exists(), f"Blender failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return json.loads(out.read_text())


def test_clip_opens_in_blender_as_animated_armatures(tmp_path, asset):  # noqa: F811
    clip = small_clip()
    path = save_clip(clip, tmp_path / "clip.usda", asset=asset)
    got = run_blender(path, tmp_path)
    assert got["import"] == ["FINISHED"]
    # the scene's range covers the clip's frames (time code i = frame i)
    assert got["frame_start"] <= 0 and got["frame_end"] >= clip.frames - 1, got
    by_character = {a["parent"]: a for a in got["armatures"]}
    assert len(got["armatures"]) == 2 and set(by_character) == {"alice", "bob"}, got["armatures"]
    for motion in clip.characters:
        arm = by_character[motion.name]
        assert arm["bones"] == HUMANOID.body_names and arm["action"]
        pos_w, _ = body_transforms(motion)
        for f in CHECK_FRAMES:
            heads = np.array([arm["heads"][str(f)][name] for name in HUMANOID.body_names])
            err = np.abs(heads - pos_w[f]).max()
            print(f"{motion.name} frame {f}: Blender bone heads vs FK {err * 1000:.4f} mm")
            assert err < 1e-3, f"{motion.name} frame {f}: bone heads differ from FK by {err * 1000:.2f} mm"


# ------------------------------------------------------------------------------------- Blender's own USD export
#
# The round trip a user makes: our clip into Blender, Blender's own USD exporter out, `warpclean import` back in.
# What Blender 5.0.1 writes (seen on this clip): no SkelRoot; the armature as /root/<parent>/<armature object>/
# <armature data> (a Skeleton whose skel:animationSource is the SkelAnimation under it); joint paths from the bone
# tree; bindTransforms = the armature's rest (edit bones) but restTransforms = the pose of the first exported
# frame; time codes = Blender frame numbers (frame_start..frame_end, our 0..T-1 after the import), and
# timeCodesPerSecond = the scene's fps: Blender's USD import sets the frame range but not the fps (the scene keeps
# its 24), so the script sets it to the clip's, as a user would. With axis/unit conversion on, Blender puts
# rotateX -90 and scale 100 on /root and authors upAxis Y, metersPerUnit 0.01.
#   - "ours": the imported armature exported as it is: our joint names and frames (loaded as our own clip).
#   - "rig": a Blender-native rig (Mixamo-style names with Blender's "mixamorig:" namespace, bones pointing along the
#     limbs: Blender's Y-along-the-bone rest orientations), posed every frame to follow ours and keyed: a foreign
#     skeleton that goes through the UsdSkel reader and the retarget.

RT_FRAMES, RT_FPS = 10, 30.0
RIG_NAMES = {"pelvis": "Hips", "torso": "Spine", "head": "Head", "right_upper_arm": "RightArm",
             "right_lower_arm": "RightForeArm", "right_hand": "RightHand", "left_upper_arm": "LeftArm",
             "left_lower_arm": "LeftForeArm", "left_hand": "LeftHand", "right_thigh": "RightUpLeg",
             "right_shin": "RightLeg", "right_foot": "RightFoot", "left_thigh": "LeftUpLeg", "left_shin": "LeftLeg",
             "left_foot": "LeftFoot"}
AXIS_CONVERSION = {"convert_orientation": True, "export_global_up_selection": "Y",
                   "export_global_forward_selection": "NEGATIVE_Z", "convert_scene_units": "CENTIMETERS"}

BLENDER_EXPORT_SCRIPT = textwrap.dedent("""
    import json, sys
    import bpy
    from mathutils import Vector

    clip, out, opts = sys.argv[-3], sys.argv[-2], json.loads(sys.argv[-1])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.wm.usd_import(filepath=clip) == {"FINISHED"}
    scene = bpy.context.scene
    imported_fps = scene.render.fps / scene.render.fps_base
    scene.render.fps, scene.render.fps_base = opts["fps"], 1.0
    src = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    export = src
    if opts["rig"]:
        names = {ours: "mixamorig:" + theirs for ours, theirs in opts["rig"].items()}
        scene.frame_set(scene.frame_start)
        data = bpy.data.armatures.new("Rig")
        rig = bpy.data.objects.new("Rig", data)
        scene.collection.objects.link(rig)
        bpy.context.view_layer.objects.active = rig
        rig.select_set(True)
        bpy.ops.object.mode_set(mode="EDIT")
        rest_w = {b.name: src.matrix_world @ b.matrix_local for b in src.data.bones}
        for b in src.data.bones:  # parents first
            eb = data.edit_bones.new(names[b.name])
            eb.head = rest_w[b.name].translation
            if b.children:
                eb.tail = rest_w[b.children[0].name].translation
            else:
                tip = {"head": (0, 0, 0.2), "right_hand": (0, -0.1, 0), "left_hand": (0, 0.1, 0)}
                eb.tail = eb.head + Vector(tip.get(b.name, (0.13, 0, -0.05)))  # feet: forward and down
            eb.roll = 0.0
            if b.parent:
                eb.parent = data.edit_bones[names[b.parent.name]]
        bpy.ops.object.mode_set(mode="OBJECT")
        # a rig bone's world matrix = ours @ (our rest world)^-1 @ (its rest world): same motion, its own frames
        offset = {b.name: rest_w[b.name].inverted() @ (rig.matrix_world @ data.bones[names[b.name]].matrix_local)
                  for b in src.data.bones}
        for f in range(scene.frame_start, scene.frame_end + 1):
            scene.frame_set(f)
            pose = {}
            for b in src.data.bones:
                rb = data.bones[names[b.name]]
                pose[b.name] = rig.matrix_world.inverted() @ src.matrix_world @ src.pose.bones[b.name].matrix \\
                    @ offset[b.name]
                if b.parent:
                    rest_rel = rb.parent.matrix_local.inverted() @ rb.matrix_local
                    basis = rest_rel.inverted() @ pose[b.parent.name].inverted() @ pose[b.name]
                else:
                    basis = rb.matrix_local.inverted() @ pose[b.name]
                pb = rig.pose.bones[rb.name]
                pb.matrix_basis = basis
                pb.keyframe_insert("location", frame=f)
                pb.keyframe_insert("rotation_quaternion", frame=f)
        export = rig
    bpy.ops.object.select_all(action="DESELECT")
    export.select_set(True)
    scene.frame_set(scene.frame_start)
    kw = {k: v for k, v in opts.items() if k not in ("fps", "rig")}
    result = bpy.ops.wm.usd_export(filepath=out, export_animation=True, export_armatures=True,
                                   selected_objects_only=True, **kw)
    print(json.dumps({"export": sorted(result), "imported_fps": imported_fps, "frame_start": scene.frame_start,
                      "frame_end": scene.frame_end}))
""")


def roundtrip_clip() -> Clip:
    """One character, RT_FRAMES frames: bent and bending knees and elbows (about their hinge axes), hips, shoulders,
    spine and head turning, the root yawing by 0.8 -> 1.7 rad (past 45°: a wrong up/left guess would show),
    tilted, travelling 1.2 m forward and bobbing."""
    t = np.linspace(0.0, 1.0, RT_FRAMES)[:, None]
    joint = quat.identity((RT_FRAMES, HUMANOID.body_count))
    rotvecs = {"right_shin": (0.3 + 0.9 * t) * [0, 1, 0], "left_shin": (1.0 - 0.5 * t) * [0, 1, 0],
               "right_lower_arm": (0.4 + 1.0 * t) * [0, 0, 1], "left_lower_arm": (-1.2 + 0.6 * t) * [0, 0, 1],
               "right_thigh": [0.1, -0.6, 0] + t * [0, -0.4, 0.2], "left_thigh": [-0.1, -0.2, -0.1] + t * [0, 0.5, 0],
               "right_foot": [0.05, 0, 0.1] + t * [0, 0.3, 0], "left_foot": [-0.1, 0, 0] + t * [0, -0.2, 0],
               "torso": [0, 0.3, 0.2] + t * [0.1, 0, -0.3], "head": [0.2, 0, 0] + t * [0, -0.1, 0.4],
               "right_upper_arm": [0.8, 0.3, 0] + t * [0, -0.5, -0.4],
               "left_upper_arm": [-0.7, 0, 0.6] + t * [0, 0.2, 0]}
    for name, v in rotvecs.items():
        joint[:, HUMANOID.body_index(name)] = quat.from_rotvec(np.asarray(v, float))
    root_pos = np.concatenate([0.5 + 1.2 * t, -0.3 + 0.4 * t, 0.82 + 0.03 * np.sin(6 * t)], axis=1)
    root_rot = quat.mul(quat.from_axis_angle([0.0, 0.0, 1.0], 0.8 + 0.9 * t[:, 0]),
                        quat.from_rotvec(np.array([[0.05, 0.15, 0.0]])))
    return Clip(RT_FPS, [CharacterMotion("alice", root_pos, root_rot, joint)], name="blender_roundtrip")


def blender_export(clip_path: Path, out: Path, tmp_path: Path, rig: bool, conversion: bool) -> dict:
    script = tmp_path / "blender_export_clip.py"
    script.write_text(BLENDER_EXPORT_SCRIPT)
    opts = {"fps": int(RT_FPS), "rig": RIG_NAMES if rig else None, **(AXIS_CONVERSION if conversion else {})}
    proc = subprocess.run([BPY_PYTHON, str(script), "--", str(clip_path), str(out), json.dumps(opts)],
                          check=False, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and out.exists(), f"Blender failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("conversion", [False, True], ids=["z_up_m", "y_up_cm"])
@pytest.mark.parametrize("rig", [False, True], ids=["ours", "rig"])
def test_blender_usd_export_imports_back(tmp_path, asset, rig, conversion):  # noqa: F811
    clip = roundtrip_clip()
    path = save_clip(clip, tmp_path / "clip.usda", asset=asset)
    exported = tmp_path / "blender_export.usda"
    info = blender_export(path, exported, tmp_path, rig, conversion)
    assert info["export"] == ["FINISHED"], info
    # what Blender wrote
    stage = Usd.Stage.Open(str(exported))
    skels = [UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    assert len(skels) == 1
    joints = [str(j).rsplit("/", 1)[-1] for j in skels[0].GetJointsAttr().Get()]
    want = [("mixamorig_" + RIG_NAMES[n]) if rig else n for n in HUMANOID.body_names]
    assert sorted(joints) == sorted(want), joints  # ":" is not allowed in a USD token: Blender writes "_"
    assert UsdGeom.GetStageUpAxis(stage) == ("Y" if conversion else "Z")
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01 if conversion else 1.0)
    # frames: Blender's frame f is time code f, and the import kept our 0..T-1 as its frame range
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, clip.frames - 1.0)
    assert stage.GetTimeCodesPerSecond() == RT_FPS and info["imported_fps"] == 24.0

    back = import_motion(exported)
    assert back.fps == clip.fps and back.frames == clip.frames
    if rig:
        assert back.meta["importer"] == "usd_skel" and back.meta["joint_map"]["torso"] == "mixamorig_Spine"
    else:  # our joint paths: loaded as one of our clips (no retarget), though Blender wrote no warpclean metadata
        assert any("loaded as it is" in n for n in back.meta["notes"]), back.meta
    pos_o, rot_o = body_transforms(clip.characters[0], "cpu")
    pos_b, rot_b = body_transforms(back.characters[0], "cpu")
    if rig:  # the retarget grounds the first frame: one vertical offset, reported, taken back here
        assert back.meta["usd_time_codes"] == [0.0, clip.frames - 1.0]
        pos_b = pos_b - [0.0, 0.0, back.meta["ground_offset_m"]]
    err_pos = float(np.linalg.norm(pos_b - pos_o, axis=-1).max())
    err_rot = float(np.degrees(quat.angle(quat.mul(quat.conj(rot_o), rot_b))).max())
    print(f"Blender export ({'rig' if rig else 'ours'}, {'Y up, cm' if conversion else 'Z up, m'}): "
          f"max {err_pos * 1000:.4f} mm, {err_rot:.4f} deg")
    assert err_pos < 0.02 and err_rot < 3.0, (err_pos, err_rot)


# ------------------------------------------------------------------------------- an animator's edit, keyed back
#
# The round trip of `warpclean key --from-dcc`: a refined clip (the demo stands in) into Blender, one elbow re-keyed
# at one frame, Blender's USD export, keys taken against the refined clip. Blender 5.0.1 writes the character as
# /root/Performer/Skeleton/Skeleton (its armature object and data, named after our Skeleton prim), so it loads as a
# character named 'Skeleton'; it also leaves out samples that repeat the one before (the demo's still tail).

KEY_FRAME, KEY_DEGREES = 40, 30.0
KEY_TOLERANCE_DEG = 1e-3  # measured 1.2e-5 deg (float32 samples); the unedited export differs by 1.7e-5 deg at most

BLENDER_EDIT_SCRIPT = textwrap.dedent("""
    import json, math, sys
    import bpy
    from mathutils import Matrix, Vector

    clip, unedited, edited, opts = sys.argv[-4], sys.argv[-3], sys.argv[-2], json.loads(sys.argv[-1])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.wm.usd_import(filepath=clip) == {"FINISHED"}
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = opts["fps"], 1.0  # the import keeps the scene's 24: set as a user must
    assert bpy.ops.wm.usd_export(filepath=unedited, export_animation=True) == {"FINISHED"}
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    pb = arm.pose.bones[opts["bone"]]
    scene.frame_set(opts["frame"])
    # our body turned about its joint axis (in its own frame): M' = M R0^-1 T R0 with R0 the bone's rest orientation
    r0 = pb.bone.matrix_local.to_3x3()
    turn = Matrix.Rotation(math.radians(opts["degrees"]), 3, Vector(opts["axis"]))
    pb.rotation_mode = "QUATERNION"
    pb.rotation_quaternion = (pb.matrix_basis.to_3x3() @ r0.inverted() @ turn @ r0).to_quaternion()
    pb.keyframe_insert("rotation_quaternion", frame=opts["frame"])
    scene.frame_set(scene.frame_start)
    assert bpy.ops.wm.usd_export(filepath=edited, export_animation=True) == {"FINISHED"}
    print(json.dumps({"armature": arm.name, "parent": arm.parent.name if arm.parent else None}))
""")


def test_blender_edit_keys_against_the_refined_clip(tmp_path, asset, capsys):  # noqa: F811
    from warpclean.cli import main
    from warpclean.demos.step_reach import make_demo_clip
    from warpclean.io.usd_clip import load_clip
    from warpclean.keys import keyable_joints, load_keys

    refined = save_clip(make_demo_clip(), tmp_path / "refined.usda", asset=asset)
    base = load_clip(refined)
    joint = "right_elbow"
    body = keyable_joints()[joint]
    bone = HUMANOID.body_names[body]
    axis = HUMANOID.bodies[body].joint.axis
    script = tmp_path / "blender_edit_clip.py"
    script.write_text(BLENDER_EDIT_SCRIPT)
    unedited, edited = tmp_path / "unedited.usda", tmp_path / "edited.usda"
    opts = {"fps": int(base.fps), "bone": bone, "frame": KEY_FRAME, "degrees": KEY_DEGREES, "axis": list(axis)}
    proc = subprocess.run([BPY_PYTHON, str(script), "--", str(refined), str(unedited), str(edited), json.dumps(opts)],
                          check=False, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and edited.exists(), f"Blender failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    # what Blender wrote: re-rooted, renamed after its armature, the same time codes
    stage = Usd.Stage.Open(str(edited))
    assert stage.GetPrimAtPath("/root/Performer/Skeleton/Skeleton").IsA(UsdSkel.Skeleton)
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, base.frames - 1.0)
    back = load_clip(unedited)
    assert [c.name for c in back.characters] == ["Skeleton"]
    # Blender's own round trip, unedited: far inside the default tolerance (0.5 deg)
    m, b = back.characters[0], base.characters[0]
    joint_err = float(np.degrees(quat.angle(quat.mul(quat.conj(b.joint_rot_b), m.joint_rot_b))).max())
    root_err = float(np.abs(m.root_pos_w - b.root_pos_w).max())
    measured = [f"Blender round trip, unedited: joints {joint_err:.2g} deg, root {root_err * 1000:.2g} mm"]
    assert joint_err < KEY_TOLERANCE_DEG and root_err < 1e-5

    keys = tmp_path / "keys.usda"
    assert main(["key", "--from-dcc", str(edited), "--base", str(refined), "-o", str(keys)]) == 0
    assert "character 'Skeleton' is the base's 'Performer'" in capsys.readouterr().out
    layer = load_keys(keys)
    assert {c: list(j) for c, j in layer.keys.items()} == {"Performer": [joint]}, layer.keys
    key = layer.keys["Performer"][joint]
    np.testing.assert_array_equal(key.frames, [KEY_FRAME])
    want = quat.mul(b.joint_rot_b[KEY_FRAME, body], quat.from_axis_angle(np.asarray(axis, float),
                                                                        np.radians(KEY_DEGREES)))
    err = float(np.degrees(quat.angle(quat.mul(quat.conj(want), key.rot_b[0]))))
    measured.append(f"Blender re-key of {joint} at frame {KEY_FRAME}: {err:.2g} deg from the edit")
    assert err < KEY_TOLERANCE_DEG

    # the unedited export: no keys, one line, exit 2, nothing written
    keys2 = tmp_path / "keys2.usda"
    rc = main(["key", "--from-dcc", str(unedited), "--base", str(refined), "-o", str(keys2)])
    err_lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err_lines) == 1 and f"{unedited}: no keys: " in err_lines[0], err_lines
    assert not keys2.exists()
    print("\n".join(measured + err_lines))  # after capsys has read the CLI's lines
