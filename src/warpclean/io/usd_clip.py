"""The USD clip format: a Clip <-> a stage of UsdSkel `SkelAnimation`s bound to the character the clip carries.

Layout written by `save_clip` (and read back by `load_clip`)::

    #usda 1.0  (upAxis "Z", metersPerUnit 1, kilogramsPerUnit 1, timeCodesPerSecond = framesPerSecond = fps,
                startTimeCode 0, endTimeCode T-1, defaultPrim "Clip",
                customLayerData {dictionary warpclean = {formatVersion, name, source, meta (JSON string)}})
    def Xform "Clip"
        def "<character>" (references = </Characters/Humanoid>)   # SkelRoot, Skeleton, bodies, joints
            over "Skeleton" (apiSchemas = ["SkelBindingAPI"])  rel skel:animationSource = <Animation>
            def SkelAnimation "Animation"
                joints = HUMANOID.joint_paths
                translations.timeSamples   pelvis: root position (m); others: body offsets
                rotations.timeSamples      pelvis: root rotation in world; others: joint rotation in the parent
                scales = 1
                double3 warpclean:rootPosition.timeSamples    the root position in float64 (see below)
    def Xform "Props"                                   # only when the clip has props
        def Sphere "<prop>" (apiSchemas = [PhysicsRigidBodyAPI, PhysicsMassAPI, PhysicsCollisionAPI,
                             MaterialBindingAPI])
            radius (m), extent, physics:mass (kg), rel material:binding:physics = </Clip/Props/Materials/<prop>>
            xformOp:translate.timeSamples (double3, centre in world, m), xformOp:orient.timeSamples (quatd)
        def Scope "Materials"
            def Material "<prop>" (apiSchemas = [PhysicsMaterialAPI])
                physics:staticFriction = physics:dynamicFriction = friction, physics:restitution
    class "Characters"
        def SkelRoot "Humanoid"                         # the character asset's default prim, copied (`clip_character`)

Frame i is time code i. Quaternions are x y z w in memory everywhere in warpclean; USD's quatf is w x y z in its
API and text (`Gf.Quatf(real, imaginary)`), but its memory layout, which `Vt.QuatfArray.FromNumpy` and
`numpy.asarray` see, is imaginary then real, i.e. x y z w: the reorder at the boundary is that layout (a test checks
`GetReal()` against our w).

Choices written down here:
- The character is written into the clip (about 50 kB of text, once per clip however many characters), not
  referenced by a file path: a clip opens on any machine and in any DCC without the asset file. Clips written
  before, which reference the asset by a path, still load; where that path does not resolve, warpclean's humanoid
  stands in when the clip's joints are its joints, with one line on stderr.
- `translations` is float3, so a root far from the origin loses precision (at 20 m a float32 step is 2 µm).
  `warpclean:rootPosition` keeps the float64 root position. `load_clip` uses it only where it rounds to the float32
  root translation stored beside it, so an edit by another tool (which will not know our attribute) wins.
- A prop is read from its world transform at each frame (any xform ops; a uniform constant scale scales the
  radius); mass and radius must be authored, friction and restitution default to `Prop`'s when no physics material
  is bound. Only Spheres directly under /Clip/Props are props.
- Reading accepts stages from other tools as long as the skeleton is ours: every Skeleton bound (directly or
  inherited) to a SkelAnimation is a character, named after the skeleton's parent prim; the animation's joint order
  may differ from ours; `metersPerUnit` and a rigid (optionally uniformly scaled) transform above the skeleton are
  applied to the root, and a Y-up stage is turned to Z up. Non-root translations must equal our body offsets
  (within 0.1 mm); scales are ignored. A frame without a sample is read as USD holds it where no interpolation
  could differ (Blender's exporter drops repeated samples: a still tail, a held pose), and refused between two
  different samples.
"""

# Over 400 lines: one file format, its writer and its reader (with every bad-input check) side by side, so that
# the two stay each other's inverse.

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdPhysics, UsdShade, UsdSkel, Vt

from .. import quat
from ..atomic import atomic_path, check_output_path
from ..character import HUMANOID, Character
from ..clip import MAX_FPS, MIN_FPS, CharacterMotion, Clip, Prop
from ..errors import InputError
from ..paths import humanoid_asset
from .clip_character import embed_characters, simulated_asset, stand_in_layer, stand_in_line

FORMAT_VERSION = 1
CLIP_PRIM = "/Clip"
PROPS_PRIM = "/Clip/Props"
MATERIALS_SCOPE = "Materials"  # /Clip/Props/Materials holds the props' physics materials
PHYSICS_PURPOSE = "physics"  # material binding purpose of physics materials (UsdPhysics)
ROOT_POSITION_ATTR = "warpclean:rootPosition"
USD_SUFFIXES = (".usda", ".usdc", ".usd")
OFFSET_TOLERANCE_M = 1e-4  # non-root joint translations must equal our body offsets this closely


# ----------------------------------------------------------------------------------------------------------- write


def save_clip(clip: Clip, path: str | os.PathLike, force: bool = False,
              asset: str | os.PathLike | None = None) -> Path:
    """Write `clip` as a USD clip stage at `path` (.usda text, .usdc/.usd binary), atomically.

    asset: the character asset written into the clip for its characters (default: the one the clip was read with,
    `clip.asset`, else warpclean's `assets/usd/humanoid.usda`).
    Refuses an existing `path` unless `force`. Returns the path written.
    """
    path = check_output_path(path, force)
    if path.suffix.lower() not in USD_SUFFIXES:
        raise InputError(path, f"output must end in one of {', '.join(USD_SUFFIXES)}")
    clip.validate()
    for prop in clip.props:
        if not Sdf.Path.IsValidIdentifier(prop.name) or prop.name == MATERIALS_SCOPE:
            raise InputError(path, f"prop name {prop.name!r} is not a usable USD prim name (letters, digits and _, "
                                   f"not starting with a digit; {MATERIALS_SCOPE!r} is reserved)")
    if len({p.name for p in clip.props}) != len(clip.props):
        raise InputError(path, f"prop names are not unique: {[p.name for p in clip.props]}")
    for motion in clip.characters:
        if not Sdf.Path.IsValidIdentifier(motion.name) or motion.name == "Props":
            raise InputError(path, f"character name {motion.name!r} is not a usable USD prim name "
                                   "(letters, digits and _, not starting with a digit; 'Props' is reserved)")
    if asset is None:
        asset = clip.asset or humanoid_asset()
    asset = Path(asset)
    if not asset.is_file():
        raise InputError(asset, "character asset not found")

    layer = _author_layer(clip, asset)
    with atomic_path(path) as tmp:
        if not layer.Export(str(tmp)):
            raise OSError(f"{path}: USD could not write the layer")
    return path


def new_animation_stage(fps: float, frames: int, default_prim: str) -> tuple[Sdf.Layer, Usd.Stage]:
    """An anonymous layer and its stage with the metadata DCCs read: Z up, metres, fps, frames 0..T-1, and an Xform
    default prim."""
    layer = Sdf.Layer.CreateAnonymous(".usda")
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(frames - 1)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, default_prim).GetPrim())
    return layer, stage


def _author_layer(clip: Clip, asset: Path) -> Sdf.Layer:
    """Build the clip layer in memory: structure through the schema API, samples through Sdf in a ChangeBlock."""
    layer, stage = new_animation_stage(clip.fps, clip.frames, CLIP_PRIM)
    info = {"formatVersion": FORMAT_VERSION, "name": clip.name, "meta": json.dumps(clip.meta, default=_json_default)}
    if clip.source is not None:
        info["source"] = str(clip.source)
    layer.customLayerData = {"warpclean": info}

    samples = []  # (attribute path, per-frame values)
    for motion in clip.characters:
        samples += author_character_animation(stage, f"{CLIP_PRIM}/{motion.name}", motion)
    samples += author_props(stage, clip.props, PROPS_PRIM)
    with Sdf.ChangeBlock():
        for attr_path, values in samples:
            for i, v in enumerate(values):
                layer.SetTimeSample(attr_path, float(i), v)
    del stage
    embed_characters(layer, [f"{CLIP_PRIM}/{m.name}" for m in clip.characters], asset)
    return layer


def author_character_animation(stage: Usd.Stage, cpath: str, motion) -> list:
    """The character prim at `cpath` (typeless until the asset reference makes it a SkelRoot), its SkelAnimation
    bound to its Skeleton; returns the (attribute path, per-frame values) to write as time samples."""
    ch = motion.character
    t = motion.frames
    stage.DefinePrim(cpath)
    anim = UsdSkel.Animation.Define(stage, f"{cpath}/Animation")
    anim.CreateJointsAttr(ch.joint_paths)
    anim.CreateScalesAttr(Vt.Vec3hArray.FromNumpy(np.ones((ch.body_count, 3), np.float16)))
    tr_attr, rot_attr = anim.CreateTranslationsAttr(), anim.CreateRotationsAttr()
    root_attr = anim.GetPrim().CreateAttribute(ROOT_POSITION_ATTR, Sdf.ValueTypeNames.Double3, custom=True)
    skel = stage.OverridePrim(f"{cpath}/Skeleton")
    UsdSkel.BindingAPI.Apply(skel).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    tr = np.empty((t, ch.body_count, 3), np.float32)
    tr[:] = ch.offsets
    tr[:, 0] = motion.root_pos_w
    rot = np.array(motion.joint_rot_b, np.float32)  # x y z w = Gf.Quatf's memory layout
    rot[:, 0] = motion.root_rot_w
    return [(tr_attr.GetPath(), [Vt.Vec3fArray.FromNumpy(tr[i]) for i in range(t)]),
            (rot_attr.GetPath(), [Vt.QuatfArray.FromNumpy(rot[i]) for i in range(t)]),
            (root_attr.GetPath(), [Gf.Vec3d(*map(float, p)) for p in motion.root_pos_w])]


def author_props(stage: Usd.Stage, props: list[Prop], parent: str, materials: bool = True) -> list:
    """Define each prop as a physics Sphere under `parent` (an Xform); returns its (attribute path, per-frame
    values) samples for the caller to write in a ChangeBlock. materials: also author and bind the physics
    materials (friction, restitution) under `parent`/Materials."""
    if not props:
        return []
    UsdGeom.Xform.Define(stage, parent)
    if materials:
        UsdGeom.Scope.Define(stage, f"{parent}/{MATERIALS_SCOPE}")
    samples = []
    for prop in props:
        sphere = UsdGeom.Sphere.Define(stage, f"{parent}/{prop.name}")
        r = float(prop.radius)
        sphere.CreateRadiusAttr(r)
        sphere.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(-r, -r, -r), Gf.Vec3f(r, r, r)]))
        prim = sphere.GetPrim()
        UsdPhysics.RigidBodyAPI.Apply(prim)
        UsdPhysics.CollisionAPI.Apply(prim)
        UsdPhysics.MassAPI.Apply(prim).CreateMassAttr(float(prop.mass))
        if materials:
            mat = UsdShade.Material.Define(stage, f"{parent}/{MATERIALS_SCOPE}/{prop.name}")
            api = UsdPhysics.MaterialAPI.Apply(mat.GetPrim())
            api.CreateStaticFrictionAttr(float(prop.friction))
            api.CreateDynamicFrictionAttr(float(prop.friction))
            api.CreateRestitutionAttr(float(prop.restitution))
            UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat, UsdShade.Tokens.weakerThanDescendants,
                                                         PHYSICS_PURPOSE)
        tr = sphere.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
        orient = sphere.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
        samples += [(tr.GetAttr().GetPath(), [Gf.Vec3d(*map(float, p)) for p in prop.pos_w]),
                    (orient.GetAttr().GetPath(), [Gf.Quatd(float(q[3]), float(q[0]), float(q[1]), float(q[2]))
                                                  for q in quat.normalize(prop.rot_w)])]
    return samples


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"clip meta value {obj!r} is not JSON serialisable")


# ------------------------------------------------------------------------------------------------------------ read


def open_layer(path: Path) -> Sdf.Layer:
    """The layer of `path`, not composed; InputError for a missing, unreadable or non-USD file."""
    if not path.exists():
        raise InputError(path, "file not found")
    if not path.is_file():
        raise InputError(path, "not a file")
    try:
        layer = Sdf.Layer.FindOrOpen(str(path))
    except Tf.ErrorException as e:
        raise InputError(path, f"not a readable USD layer ({_first_line(e)})") from None
    if layer is None:
        raise InputError(path, "not a readable USD layer")
    return layer


def open_stage(path: Path, above: Sdf.Layer | None = None) -> Usd.Stage:
    """The stage of `path` (with the opinions of `above` over it); InputError for a missing, unreadable or non-USD
    file."""
    layer = open_layer(path)
    try:
        stage = Usd.Stage.Open(layer) if above is None else Usd.Stage.Open(layer, above)
    except Tf.ErrorException as e:
        raise InputError(path, f"not a readable USD layer ({_first_line(e)})") from None
    if stage is None:
        raise InputError(path, "not a readable USD layer")
    return stage


def stage_fps(stage: Usd.Stage, path: Path) -> float:
    """The stage's timeCodesPerSecond as fps; InputError outside (MIN_FPS, MAX_FPS]."""
    fps = float(stage.GetTimeCodesPerSecond())
    if not np.isfinite(fps) or not (MIN_FPS < fps <= MAX_FPS):
        raise InputError(path, f"fps {fps:g} (timeCodesPerSecond) is outside ({MIN_FPS:g}, {MAX_FPS:g}]")
    return fps


def load_clip(path: str | os.PathLike, character: Character = HUMANOID) -> Clip:
    """Read a clip stage (written by `save_clip` or another tool, with our skeleton) into a validated Clip.

    fps comes from timeCodesPerSecond; frames are the time codes start..end (each with a sample, or where USD's
    value is unambiguous: a run of equal samples, or before the first and after the last sample).
    `source` is `path`; the source recorded at save time goes to `meta["source"]` unless meta already has one.
    Raises InputError naming the file for a missing, unreadable or malformed file, no characters, a foreign
    skeleton, missing samples, zero frames, NaN and fps outside (1, 1000].
    An older clip whose character asset path does not resolve here is read with warpclean's humanoid in its place
    when its animations have exactly the humanoid's joints (one line on stderr says so); otherwise InputError.
    """
    path = Path(path)
    above, missing = stand_in_layer(open_layer(path))  # before composing: USD would warn on stderr
    stage = open_stage(path, above)
    if not missing:
        return _read_clip(path, stage, character)
    try:
        clip = _read_clip(path, stage, character, stand_in=True)
    except InputError as err:
        raise InputError(path, f"character asset {missing[0]!r} not found, and warpclean's humanoid cannot stand "
                               f"in: {err.problem}") from None
    print(stand_in_line(path, missing), file=sys.stderr)
    return clip


def _read_clip(path: Path, stage: Usd.Stage, character: Character, stand_in: bool = False) -> Clip:
    """load_clip's reading of the composed stage. stand_in: the character is warpclean's in place of a missing
    asset, so every animation must name exactly its joints."""
    fps = stage_fps(stage, path)
    bound = _bound_skeletons(stage, path)
    if not bound:
        errors = [str(e) for e in stage.GetCompositionErrors()]
        hint = f" ({errors[0]})" if errors else ""
        raise InputError(path, f"no characters: no Skeleton bound to a SkelAnimation{hint}")
    if stand_in:
        for _, _, anim in bound:
            extra = sorted(set(anim.GetJointsAttr().Get() or []) - set(character.joint_paths))
            if extra:
                raise InputError(path, f"skeleton does not match warpclean's humanoid: animation {anim.GetPath()} "
                                       f"has joints it lacks {extra[:4]}{' ...' if len(extra) > 4 else ''}")
    times = _frame_times(stage, [anim for _, _, anim in bound], path)
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))

    motions = [_read_motion(path, name, skel, anim, times, mpu, character) for name, skel, anim in bound]
    info = dict(stage.GetRootLayer().customLayerData.get("warpclean", {}))
    meta = _read_meta(info, path)
    if info.get("source") and "source" not in meta:
        meta["source"] = info["source"]
    props = [read_prop(path, prim, times, mpu) for prim in prop_prims(stage)]
    up = z_up_rotation(stage)
    if up is not None:
        for m in motions:
            m.root_pos_w, m.root_rot_w = quat.rotate(up, m.root_pos_w), quat.mul(up, m.root_rot_w)
        for p in props:
            turn_prop_z_up(p, up)
    clip = Clip(fps, motions, name=str(info.get("name", path.stem)), source=str(path), props=props, meta=meta,
                asset=simulated_asset(stage, bound[0][1]), start_time_code=float(times[0]))
    clip.validate()
    for m in motions:  # after validation (which refuses non-unit ones): tidy the float32 rounding
        m.root_rot_w[:] = quat.normalize(m.root_rot_w)
        m.joint_rot_b[:] = quat.normalize(m.joint_rot_b)
    return clip


def z_up_rotation(stage: Usd.Stage) -> np.ndarray | None:
    """The rotation that turns the stage's world to our Z up: None for a Z-up stage, +90° about X for a Y-up one.

    (Blender's export with axis conversion puts rotateX -90 on its root prim and says upAxis Y; Y -> Z, Z -> -Y.)"""
    if UsdGeom.GetStageUpAxis(stage) != UsdGeom.Tokens.y:
        return None
    return quat.from_axis_angle([1.0, 0.0, 0.0], np.pi / 2)


def turn_prop_z_up(prop: Prop, up: np.ndarray) -> None:
    """Rotate `prop`'s trajectory in place by `up` (from `z_up_rotation`)."""
    prop.pos_w, prop.rot_w = quat.rotate(up, prop.pos_w), quat.mul(up, prop.rot_w)


def prop_prims(stage: Usd.Stage) -> list[Usd.Prim]:
    """The Spheres directly under /Clip/Props."""
    parent = stage.GetPrimAtPath(PROPS_PRIM)
    return [p for p in parent.GetChildren() if p.IsA(UsdGeom.Sphere)] if parent else []


def prop_sample_times(prim: Usd.Prim) -> np.ndarray:
    """Time codes at which the prop's world transform is sampled (itself and its ancestors); empty if static."""
    times = set()
    for p in _ancestors(prim):
        if p.IsA(UsdGeom.Xformable):
            times.update(UsdGeom.Xformable(p).GetTimeSamples())
    return np.array(sorted(times), np.float64)


def read_prop(path: Path, prim: Usd.Prim, times: np.ndarray, mpu: float, radius: float | None = None,
              mass: float | None = None) -> Prop:
    """The prop of Sphere `prim` at time codes `times` [T] (metres from `mpu` metres per unit).

    radius (m) and mass (kg), when given, replace what the file says; otherwise the file must author both.
    """
    where = f"prop {prim.GetPath()}"
    sphere = UsdGeom.Sphere(prim)
    mats, pos_w, rot_w = [], np.empty((len(times), 3)), np.empty((len(times), 4))
    cache = UsdGeom.XformCache()
    for t in times:
        cache.SetTime(Usd.TimeCode(t))
        mats.append(np.array(cache.GetLocalToWorldTransform(prim), np.float64))
    mats = np.stack(mats) if mats else np.zeros((0, 4, 4))
    if not np.isfinite(mats).all():
        f = int(np.argmax(~np.isfinite(mats).all(axis=(1, 2))))
        raise InputError(path, f"{where}: non-finite transform at time code {times[f]:g}")
    a = mats[:, :3, :3]
    scales = np.cbrt(np.linalg.det(a)) if len(times) else np.ones(1)
    if (scales <= 0).any() or np.ptp(scales) > 1e-6 * scales.max():
        raise InputError(path, f"{where} has a mirrored or time-varying scale")
    r = np.swapaxes(a / scales[:, None, None], 1, 2)
    if len(times) and np.abs(r @ np.swapaxes(r, 1, 2) - np.eye(3)).max() > 1e-5:
        raise InputError(path, f"{where} has a non-uniform scale or shear")
    pos_w[:] = mats[:, 3, :3] * mpu
    rot_w[:] = quat.continuous(quat.from_matrix(r)) if len(times) else rot_w
    k = float(scales[0]) * mpu
    if radius is None:
        attr = sphere.GetRadiusAttr()
        if not attr.HasAuthoredValue():
            raise InputError(path, f"{where} has no radius (author radius or pass --prop-radius)")
        radius = float(attr.Get()) * k
    if mass is None:
        attr = UsdPhysics.MassAPI(prim).GetMassAttr() if prim.HasAPI(UsdPhysics.MassAPI) else None
        if not attr or not attr.HasAuthoredValue() or not float(attr.Get()) > 0:
            raise InputError(path, f"{where} has no mass (apply MassAPI with physics:mass > 0 or pass --prop-mass)")
        mass = float(attr.Get())
    friction, restitution = Prop.friction, Prop.restitution
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(PHYSICS_PURPOSE)
    if material and material.GetPrim().HasAPI(UsdPhysics.MaterialAPI):
        api = UsdPhysics.MaterialAPI(material.GetPrim())
        authored = lambda a, default: float(a.Get()) if a and a.HasAuthoredValue() else default  # noqa: E731
        friction = authored(api.GetDynamicFrictionAttr(), friction)
        restitution = authored(api.GetRestitutionAttr(), restitution)
    return Prop(prim.GetName(), float(radius), float(mass), pos_w, rot_w, friction, restitution)


def _first_line(e: Exception) -> str:
    """USD's own words from a Tf error ("Error in 'f' at line n in file x : 'message'"), first message only."""
    for line in str(e).splitlines():
        m = re.search(r" : '(.*)'\s*$", line)
        if m:
            return m.group(1)[:200]
    return " ".join(str(e).split())[:200]


def _bound_skeletons(stage: Usd.Stage, path: Path) -> list[tuple[str, Usd.Prim, UsdSkel.Animation]]:
    """(character name, Skeleton prim, its SkelAnimation) for every bound skeleton outside /Clip/Props."""
    found, names = [], set()
    for prim in stage.Traverse():
        if prim.GetPath().HasPrefix(PROPS_PRIM) or not prim.IsA(UsdSkel.Skeleton):
            continue
        src = UsdSkel.BindingAPI(prim).GetInheritedAnimationSource()
        if not src or not src.IsA(UsdSkel.Animation):
            continue
        parent = prim.GetParent()
        name = parent.GetName() if parent and not parent.IsPseudoRoot() else prim.GetName()
        if name in names:
            name = str(prim.GetPath()).strip("/").replace("/", "_")
        names.add(name)
        found.append((name, prim, UsdSkel.Animation(src)))
    return found


def _frame_times(stage: Usd.Stage, anims: list[UsdSkel.Animation], path: Path) -> np.ndarray:
    """The time codes of the frames: the stage's start..end, else the span of the animations' samples."""
    if stage.HasAuthoredTimeCodeRange():
        start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    else:
        sampled = [s for a in anims for attr in (a.GetRotationsAttr(), a.GetTranslationsAttr())
                   for s in attr.GetTimeSamples()]
        if not sampled:
            raise InputError(path, "zero frames: the animation has no time samples")
        start, end = min(sampled), max(sampled)
    if not (np.isfinite(start) and np.isfinite(end)) or end < start:
        raise InputError(path, f"zero frames: time code range {start:g}..{end:g} is empty")
    return start + np.arange(int(np.floor(end - start + 1e-9)) + 1, dtype=np.float64)


def _read_motion(path: Path, name: str, skel: Usd.Prim, anim: UsdSkel.Animation, times: np.ndarray, mpu: float,
                 character: Character) -> CharacterMotion:
    ours = character.joint_paths
    skel_joints = list(UsdSkel.Skeleton(skel).GetJointsAttr().Get() or [])
    if skel_joints != ours:
        raise InputError(path, f"skeleton does not match warpclean's humanoid: {skel.GetPath()} "
                               f"{_joint_difference(skel_joints, ours)}")
    anim_joints = list(anim.GetJointsAttr().Get() or [])
    missing = [j for j in ours if j not in anim_joints]
    if missing:
        raise InputError(path, f"skeleton does not match warpclean's humanoid: animation {anim.GetPath()} "
                               f"lacks joints {missing[:4]}{' ...' if len(missing) > 4 else ''}")
    order = np.array([anim_joints.index(j) for j in ours])

    where = f"animation {anim.GetPath()}"
    tr = _read_samples(path, where, anim.GetTranslationsAttr(), times, len(anim_joints), 3)[:, order]
    rot = _read_samples(path, where, anim.GetRotationsAttr(), times, len(anim_joints), 4)[:, order]
    for arr, label in ((tr, "translations"), (rot, "rotations")):
        bad = ~np.isfinite(arr).all(axis=(1, 2))
        if bad.any():
            raise InputError(path, f"{where}: non-finite {label} at time code {times[np.argmax(bad)]:g}")
    root_pos = tr[:, 0].astype(np.float64)
    root_pos = _precise_root(anim, times, root_pos)

    # The skeleton's own placement in the stage (identity in our clips), and the stage's unit.
    xf_rot, xf_pos, scale = _skeleton_placement(path, skel, times)
    k = scale * mpu
    err = np.abs(tr[:, 1:].astype(np.float64) * k - character.offsets[1:]).max()
    if err > OFFSET_TOLERANCE_M:
        j = int(np.argmax(np.abs(tr[:, 1:].astype(np.float64) * k - character.offsets[1:]).max(axis=(0, 2)))) + 1
        raise InputError(path, f"skeleton does not match warpclean's humanoid: joint {ours[j]!r} translation "
                               f"differs from its body offset by {err:.4g} m")
    root_rot = rot[:, 0].astype(np.float64)
    if xf_rot is not None:
        root_pos = quat.rotate(xf_rot, root_pos) * k + xf_pos * mpu
        root_rot = quat.mul(xf_rot, root_rot)
    elif mpu != 1.0:
        root_pos = root_pos * mpu
    joint_rot = rot.astype(np.float64)
    joint_rot[:, 0] = quat.identity()
    return CharacterMotion(name, root_pos, quat.continuous(root_rot), quat.continuous(joint_rot), character)


def _joint_difference(got: list[str], ours: list[str]) -> str:
    if len(got) != len(ours):
        return f"has {len(got)} joints, expected {len(ours)} ({', '.join(ours[:3])}, ...)"
    i = next(i for i, (a, b) in enumerate(zip(got, ours)) if a != b)
    return f"joint {i} is {got[i]!r}, expected {ours[i]!r}"


def _read_samples(path: Path, where: str, attr: Usd.Attribute, times: np.ndarray, n: int, width: int) -> np.ndarray:
    """Values of `attr` at every time code as a float32 array [T, n, width]; a default-only attribute is constant."""
    label = attr.GetName()
    out = np.empty((len(times), n, width), np.float32)
    sampled = np.asarray(attr.GetTimeSamples(), np.float64)
    if sampled.size == 0:
        value = attr.Get()
        if value is None:
            raise InputError(path, f"{where}: no {label} (neither time samples nor a value)")
        out[:] = _as_array(path, where, label, value, n, width, None)
        return out
    have = np.isin(times, sampled)
    for t in times[~have]:
        # a sparse writer (Blender's) drops samples that repeat: past the first or last one USD holds it, and a gap
        # between two equal samples is that value; a gap between different ones is a lost frame
        i = int(np.searchsorted(sampled, t))
        if 0 < i < len(sampled) and not np.array_equal(np.asarray(attr.Get(Usd.TimeCode(sampled[i - 1]))),
                                                       np.asarray(attr.Get(Usd.TimeCode(sampled[i])))):
            raise InputError(path, f"{where}: missing {label} sample at time code {t:g}, between different samples "
                                   f"at {sampled[i - 1]:g} and {sampled[i]:g} ({int((~have).sum())} of {len(times)} "
                                   "frames without a sample)")
    for i, t in enumerate(times):
        out[i] = _as_array(path, where, label, attr.Get(Usd.TimeCode(t)), n, width, t)
    return out


def _as_array(path, where, label, value, n, width, t) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float32)
    if arr.shape != (n, width):
        at = "" if t is None else f" at time code {t:g}"
        raise InputError(path, f"{where}: {label}{at} have shape {arr.shape}, expected ({n}, {width})")
    return arr


def _precise_root(anim: UsdSkel.Animation, times: np.ndarray, root_pos: np.ndarray) -> np.ndarray:
    """Our float64 root position where it agrees with the float32 translation (else another tool edited it)."""
    attr = anim.GetPrim().GetAttribute(ROOT_POSITION_ATTR)
    if not attr or not attr.HasAuthoredValue():
        return root_pos
    sampled = np.asarray(attr.GetTimeSamples(), np.float64)
    if not np.isin(times, sampled).all():
        return root_pos
    precise = np.array([tuple(attr.Get(Usd.TimeCode(t))) for t in times], np.float64)
    same = (precise.astype(np.float32) == root_pos.astype(np.float32)).all(axis=1)
    return np.where(same[:, None], precise, root_pos)


def _skeleton_placement(path: Path, skel: Usd.Prim, times: np.ndarray):
    """Rotation [T,4] (or None for identity), translation [T,3] and uniform scale of the skeleton in the stage."""
    xformable = UsdGeom.Xformable(skel)
    cache = UsdGeom.XformCache(Usd.TimeCode(times[0]))
    varying = any(UsdGeom.Xformable(p).TransformMightBeTimeVarying()
                  for p in _ancestors(skel) if p.IsA(UsdGeom.Xformable))
    mats = []
    for t in (times if varying else times[:1]):
        cache.SetTime(Usd.TimeCode(t))
        mats.append(np.array(cache.GetLocalToWorldTransform(xformable.GetPrim()), np.float64))
    mats = np.stack(mats)
    if np.allclose(mats, np.eye(4), atol=1e-12, rtol=0):
        return None, None, 1.0
    a = mats[:, :3, :3]  # Gf matrices act on row vectors: p_world = p @ a + translation
    scales = np.cbrt(np.linalg.det(a))
    if (scales <= 0).any() or np.ptp(scales) > 1e-6 * scales.max():
        raise InputError(path, f"skeleton {skel.GetPath()} has a mirrored or time-varying scale")
    r = np.swapaxes(a / scales[:, None, None], 1, 2)  # column-vector rotation matrices
    if np.abs(r @ np.swapaxes(r, 1, 2) - np.eye(3)).max() > 1e-5:
        raise InputError(path, f"skeleton {skel.GetPath()} has a non-uniform scale or shear")
    rot = np.broadcast_to(quat.from_matrix(r), (len(times), 4))
    pos = np.broadcast_to(mats[:, 3, :3], (len(times), 3))
    return rot, pos, float(scales[0])


def _ancestors(prim: Usd.Prim):
    while prim and not prim.IsPseudoRoot():
        yield prim
        prim = prim.GetParent()


def _read_meta(info: dict, path: Path) -> dict:
    text = info.get("meta")
    if not text:
        return {}
    try:
        meta = json.loads(text)
    except (TypeError, ValueError):
        raise InputError(path, "customLayerData warpclean.meta is not valid JSON") from None
    return meta if isinstance(meta, dict) else {"meta": meta}
