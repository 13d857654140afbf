"""Portable clips: a clip carries its character, so it opens wherever it is copied, with or without warpclean.

Clips written before (the character referenced by a file path) still load; where that path does not resolve,
warpclean's humanoid stands in when the joints are its joints (one line on stderr), else one line refuses them.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdPhysics, Vt

from warpclean import HUMANOID, InputError
from warpclean.cli import main
from warpclean.io.clip_character import CHARACTERS_PRIM, bundled_digest, character_digest
from warpclean.io.usd_clip import load_clip, save_clip
from warpclean.kinematics import body_transforms
from warpclean.paths import humanoid_asset
from warpclean.sim.usd_character import body_mass_properties, body_path


def assert_same_clip(a, b) -> None:
    assert (a.fps, a.frames, a.name) == (b.fps, b.frames, b.name)
    assert [m.name for m in a.characters] == [m.name for m in b.characters]
    for ma, mb in zip(a.characters, b.characters):
        np.testing.assert_array_equal(ma.root_pos_w, mb.root_pos_w)
        np.testing.assert_array_equal(ma.root_rot_w, mb.root_rot_w)
        np.testing.assert_array_equal(ma.joint_rot_b, mb.joint_rot_b)
    assert [p.name for p in a.props] == [p.name for p in b.props]
    for pa, pb in zip(a.props, b.props):
        np.testing.assert_array_equal(pa.pos_w, pb.pos_w)
        assert (pa.radius, pa.mass) == (pb.radius, pb.mass)


def move_away(clip: Path, tmp_path: Path) -> Path:
    """Copy `clip` into another, deeper tree and delete the folder it was written in (with its neighbours)."""
    moved = tmp_path / "elsewhere" / "a" / "b" / clip.name
    moved.parent.mkdir(parents=True)
    shutil.copyfile(clip, moved)
    shutil.rmtree(clip.parent)
    return moved


@pytest.fixture()
def written(tmp_path) -> Path:
    """A folder with a demo clip, the same clip through `warpclean export` and `warpclean import`, and a kick."""
    folder = tmp_path / "written"
    folder.mkdir()
    assert main(["demo", "-o", str(folder / "demo.usda")]) == 0
    assert main(["export", str(folder / "demo.usda"), "-o", str(folder / "demo.bvh")]) == 0
    assert main(["import", str(folder / "demo.bvh"), "-o", str(folder / "imported.usda")]) == 0
    assert main(["demo", "--kick", "-o", str(folder / "kick.usdc")]) == 0
    return folder


@pytest.mark.parametrize("name", ["demo.usda", "imported.usda", "kick.usdc"])
def test_a_copied_clip_loads_the_same_after_the_original_is_gone(written, tmp_path, name):
    before = load_clip(written / name)
    moved = move_away(written / name, tmp_path)
    assert not written.exists()
    after = load_clip(moved)
    assert_same_clip(after, before)
    assert after.asset is None and before.asset is None  # warpclean's humanoid, carried: the bundled one simulates


def test_the_run_directory_writer_keeps_no_path_to_the_install(written, tmp_path):
    """`save_run_clip` (a run's reference and refined clips) wrote an absolute path into the install before."""
    from warpclean.train.clean import save_run_clip

    clip = load_clip(written / "kick.usdc")
    run = tmp_path / "run"
    run.mkdir()
    save_run_clip(clip, run / "reference.usdc")
    layer = Sdf.Layer.FindOrOpen(str(run / "reference.usdc"))
    assert [p for p in layer.GetExternalReferences() if p] == []  # no asset path at all ('' is an internal one)
    before = load_clip(run / "reference.usdc")
    assert_same_clip(load_clip(move_away(run / "reference.usdc", tmp_path)), before)


# Runs in a bare Python with pxr only (`-I`: no PYTHONPATH, no user site): what usdview composes and shows.
PXR_ONLY = textwrap.dedent("""
    import json, sys
    from pxr import Usd, UsdGeom, UsdPhysics, UsdSkel, UsdValidation
    stage = Usd.Stage.Open(sys.argv[1])
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()  # what usdchecker runs
    root = stage.GetPrimAtPath("/Clip/Performer")
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Clip/Performer/Skeleton"))
    anim = UsdSkel.BindingAPI(skel.GetPrim()).GetInheritedAnimationSource()
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(skel)
    world = [[list(m.ExtractTranslation()) for m in query.ComputeJointSkelTransforms(Usd.TimeCode(f))]
             for f in (0, 40)]
    bodies = [p for p in Usd.PrimRange(root) if p.HasAPI(UsdPhysics.RigidBodyAPI)]
    joints = [p for p in Usd.PrimRange(root) if p.IsA(UsdPhysics.Joint)]
    ball = stage.GetPrimAtPath("/Clip/Props/Ball")
    print(json.dumps({
        "errors": [str(e) for e in stage.GetCompositionErrors()],
        "validators": len(validators),
        "invalid": [e.GetMessage() for e in UsdValidation.ValidationContext(validators).Validate(stage)],
        "layers": [layer.identifier for layer in stage.GetUsedLayers() if not layer.anonymous],
        "root_is_skelroot": root.IsA(UsdSkel.Root),
        "joints": list(skel.GetJointsAttr().Get()),
        "animation": str(anim.GetPath()) if anim else "",
        "skel_world": world,
        "masses": {p.GetName(): UsdPhysics.MassAPI(p).GetMassAttr().Get() for p in bodies},
        "joint_body0": {p.GetName(): [str(t) for t in UsdPhysics.Joint(p).GetBody0Rel().GetTargets()] for p in joints},
        "guides": sum(1 for p in Usd.PrimRange(root) if p.IsA(UsdGeom.Gprim)),
        "ball_mass": UsdPhysics.MassAPI(ball).GetMassAttr().Get() if ball else None,
        "warpclean_imported": "warpclean" in sys.modules,
    }))
""")


def test_a_copied_clip_composes_in_pxr_alone(written, tmp_path):
    clip = load_clip(written / "kick.usdc")
    moved = move_away(written / "kick.usdc", tmp_path)
    done = subprocess.run([sys.executable, "-I", "-c", PXR_ONLY, str(moved)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["errors"] == [] and got["layers"] == [str(moved)] and not got["warpclean_imported"]
    assert got["validators"] > 20 and got["invalid"] == []
    assert got["root_is_skelroot"] and got["joints"] == HUMANOID.joint_paths
    assert got["animation"] == "/Clip/Performer/Animation"
    # the skeleton USD poses is warpclean's forward kinematics (the skeleton sits at the stage origin)
    pos_b, _ = body_transforms(clip.characters[0], "cpu")
    np.testing.assert_allclose(np.array(got["skel_world"]), pos_b[[0, 40]], atol=1e-5, rtol=0)
    assert got["masses"] == pytest.approx({b.name: body_mass_properties(b).mass for b in HUMANOID.bodies}, rel=1e-6)
    assert got["joint_body0"]["abdomen"] == ["/Clip/Performer/Bodies/pelvis"]  # the copy's targets, remapped
    assert got["guides"] == sum(len(b.shapes) for b in HUMANOID.bodies)
    assert got["ball_mass"] == pytest.approx(clip.props[0].mass)


def test_a_character_other_than_the_humanoid_travels_and_is_simulated(tmp_path):
    """A clip written against a custom asset (a 3 kg heavier head) carries it; moved without the asset, the
    simulation gets a copy of that character (from the cache), not warpclean's humanoid."""
    from warpclean.demos.step_reach import make_demo_clip

    folder = tmp_path / "project"
    folder.mkdir()
    heavy = folder / "heavy_head.usda"
    shutil.copyfile(humanoid_asset(), heavy)
    stage = Usd.Stage.Open(str(heavy))
    UsdPhysics.MassAPI(stage.GetPrimAtPath(body_path("head"))).GetMassAttr().Set(8.0)
    stage.GetRootLayer().Save()
    want = character_digest(Sdf.Layer.FindOrOpen(str(heavy)), Sdf.Path("/Humanoid"))
    assert want != bundled_digest()
    del stage

    moved = move_away(save_clip(make_demo_clip(), folder / "demo.usda", asset=heavy), tmp_path)
    clip = load_clip(moved)
    assert clip.asset is not None and Path(clip.asset).is_file()
    cached = Sdf.Layer.FindOrOpen(clip.asset)
    assert character_digest(cached, Sdf.Path("/Humanoid")) == want
    assert cached.GetPrimAtPath(body_path("head")).attributes["physics:mass"].default == 8.0
    # saved again from where it was read, the clip carries the same character
    again = save_clip(clip, tmp_path / "again.usda")
    assert character_digest(Sdf.Layer.FindOrOpen(str(again)), CHARACTERS_PRIM.AppendChild("Humanoid")) == want

    import newton

    from warpclean.sim.character_model import add_character

    builder = newton.ModelBuilder()
    idx = add_character(builder, clip.asset)
    assert builder.body_mass[int(idx.body[HUMANOID.body_index("head")])] == pytest.approx(8.0, rel=1e-5)


def test_a_copied_review_stage_reads_back(tmp_path):
    """The review stage (raw and refined side by side) carries the character the same way."""
    from warpclean.demos.step_reach import DemoConfig, make_demo_clip
    from warpclean.review.stage import read_review_stage, write_review_stage

    raw = make_demo_clip(DemoConfig(seconds=1.0))
    refined = make_demo_clip(DemoConfig(seconds=1.0, float_height=0.0, slide_distance=0.0, arm_into_chest=False))
    folder = tmp_path / "review"
    folder.mkdir()
    path = write_review_stage(raw, refined, folder / "review.usda", layout="side", device="cpu")
    assert [p for p in Sdf.Layer.FindOrOpen(str(path)).GetExternalReferences() if p] == []
    before = read_review_stage(path)
    after = read_review_stage(move_away(path, tmp_path))
    for a, b in zip(after, before):
        assert_same_clip(a, b)


# ------------------------------------------------------------------------------------- clips written before


def write_old_style_clip(folder: Path, demo: Path, asset_ref: str) -> Path:
    """The clip as warpclean wrote it before: no character inside, a file path reference instead."""
    layer = Sdf.Layer.OpenAsAnonymous(str(demo))
    edit = Sdf.BatchNamespaceEdit()
    edit.Add(CHARACTERS_PRIM, Sdf.Path.emptyPath)
    assert layer.Apply(edit)
    layer.pseudoRoot.ClearInfo("kilogramsPerUnit")
    for spec in layer.GetPrimAtPath("/Clip").nameChildren:
        if "Skeleton" in spec.nameChildren:
            spec.referenceList.ClearEdits()
            spec.referenceList.Prepend(Sdf.Reference(asset_ref))
    out = folder / "old.usda"
    layer.Export(str(out))
    return out


def test_an_old_clip_loads_with_its_asset_then_with_the_bundled_one_once_moved(written, tmp_path, capsys):
    checkout = tmp_path / "checkout"
    (checkout / "assets" / "usd").mkdir(parents=True)
    (checkout / "clips").mkdir()
    asset = checkout / "assets" / "usd" / "humanoid.usda"
    shutil.copyfile(humanoid_asset(), asset)
    old = write_old_style_clip(checkout / "clips", written / "demo.usda", "../assets/usd/humanoid.usda")
    want = load_clip(written / "demo.usda")
    capsys.readouterr()

    here = load_clip(old)  # the path resolves: as before, that asset is simulated and nothing is said
    assert Path(here.asset) == asset.resolve() and capsys.readouterr().err == ""
    assert_same_clip(here, want)

    moved = tmp_path / "render_node" / "old.usda"
    moved.parent.mkdir()
    shutil.copyfile(old, moved)
    shutil.rmtree(checkout)
    clip = load_clip(moved)
    err = capsys.readouterr().err
    assert err == (f"{moved}: character asset '../assets/usd/humanoid.usda' not found; loaded with warpclean's own "
                   "humanoid, whose joints it animates\n")
    assert_same_clip(clip, want)
    assert Path(clip.asset) == humanoid_asset().resolve()

    # saved again, it carries the character and loads quietly anywhere
    again = save_clip(clip, tmp_path / "render_node" / "again.usda")
    here = load_clip(again)
    assert_same_clip(load_clip(move_away(again, tmp_path)), here)
    assert capsys.readouterr().err == ""


def test_an_old_clip_of_another_skeleton_with_a_lost_asset_is_refused_in_one_line(written, tmp_path, capsys):
    old = write_old_style_clip(tmp_path, written / "demo.usda", "../nowhere/humanoid.usda")
    layer = Sdf.Layer.FindOrOpen(str(old))
    offsets = layer.GetAttributeAtPath("/Clip/Performer/Animation.translations")
    for t in layer.ListTimeSamplesForPath(offsets.path):  # a longer shin: proportions that are not ours
        tr = np.array(layer.QueryTimeSample(offsets.path, t))
        tr[HUMANOID.body_index("right_shin"), 2] -= 0.05
        layer.SetTimeSample(offsets.path, t, Vt.Vec3fArray.FromNumpy(tr.astype(np.float32)))
    layer.Save()
    capsys.readouterr()

    with pytest.raises(InputError) as err:
        load_clip(old)
    assert str(err.value).startswith(f"{old}: character asset '../nowhere/humanoid.usda' not found, and "
                                     "warpclean's humanoid cannot stand in: skeleton does not match")
    assert "\n" not in str(err.value)

    assert main(["export", str(old), "-o", str(tmp_path / "old.bvh")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"warpclean export: {old}: character asset") and \
        "translation differs from its body offset" in lines[0]
    assert not (tmp_path / "old.bvh").exists()
