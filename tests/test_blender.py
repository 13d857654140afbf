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

from warpclean import HUMANOID, quat
from warpclean.clip import CharacterMotion, Clip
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
