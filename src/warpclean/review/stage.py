"""The review stage: the raw and the refined clip in one USD stage, to judge a cleanup in a DCC.

Layout written by `write_review_stage` (Z up, metres, timeCodesPerSecond = framesPerSecond = fps, frames 0..T-1)::

    /Review                               Xform, defaultPrim; customLayerData warpclean = {kind "review", layout,
                                          raw, refined, worstPenetrationFrames {raw: {<char>: [frames]}, refined: ...}}
      Raw                                 Xform (side layout: Refined is translated along +Y beside it)
        <char>_raw                        the character (SkelRoot), carried in the stage as in the clip format:
          Skeleton                          skel:animationSource -> Animation
          Animation                         SkelAnimation (translations, rotations, scales; float64 root)
          warpclean:character               the character's name in its clip
          warpclean:penetration_m           per frame: self-penetration depth rho_t, m
          warpclean:lowestPoint_m           per frame: lowest collision point h_t, m
          warpclean:footContact             per frame: int[] 1 where the foot is in a stance (order: warpclean:feet)
          warpclean:footSpeed_m_s           per frame: float[] horizontal foot speed, m/s
          warpclean:worstPenetrationFrames  int[] the deepest penetration frames (peaks, deepest first)
          warpclean:worstPenetrationPairs   string[] their body pairs "body-body"
        <char>_raw_shapes                 Xform: one Xform per body (time-sampled translate + orient from our FK),
          <body>/<shape>                    holding its Sphere / Capsule (axis Z) / Cube (scaled) in displayColor
        <prop>_raw                        a prop's Sphere (radius) with its time-sampled translate + orient
      Refined                             the same for the refined clip (<char>_refined, teal)
      Camera                              follows the pelvises (smoothed), a three-quarter view from the front right
    Characters                            class: the character asset's default prim, copied (`io.clip_character`)

Colours: raw pink, refined teal, one shade per character (`warpclean.review.colors`). `load_clip` reads a review
stage as a clip whose characters are named <char>_raw and <char>_refined (the side offset lands in their root);
`read_review_stage` gives back the two clips.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from .. import quat
from ..atomic import atomic_path, check_output_path
from ..clip import Clip
from ..errors import InputError
from ..io.clip_character import embed_characters
from ..io.usd_clip import USD_SUFFIXES, author_character_animation, new_animation_stage
from ..kinematics import body_transforms
from ..paths import humanoid_asset
from .colors import role_color
from .geometry import motion_shapes_w

REVIEW_PRIM = "/Review"
ROLES = (("raw", "Raw"), ("refined", "Refined"))
LAYOUTS = ("overlay", "side")
SIDE_MARGIN_M = 0.5  # gap between the raw and the refined characters' widest reach in the side layout
CAMERA_DISTANCE_M = 4.0
CAMERA_HEIGHT_M = 0.4  # above the pelvis
CAMERA_AZIMUTH_DEG = -55.0  # from +X (the characters' forward) towards -Y (their right)
CAMERA_SMOOTH_S = 0.5  # moving-average window of the followed point
WORST_FRAMES = 5


def write_review_stage(raw: Clip, refined: Clip, path: str | os.PathLike, force: bool = False,
                       layout: str = "overlay", device: str | None = None, reports=None) -> Path:
    """Write the review stage of `raw` and `refined` at `path` (.usda/.usdc), atomically.

    layout: "overlay" (both at their own place) or "side" (refined moved along +Y beside raw).
    reports: (raw ArtifactReport, refined ArtifactReport) when already computed; else both are analysed on `device`.
    Raises InputError for an existing output (unless force), a bad suffix or layout, or clips that do not pair up
    (different fps or frame counts, or character counts).
    """
    path = check_output_path(path, force)
    if path.suffix.lower() not in USD_SUFFIXES:
        raise InputError(path, f"output must end in one of {', '.join(USD_SUFFIXES)}")
    if layout not in LAYOUTS:
        raise InputError(path, f"layout {layout!r}: expected one of {', '.join(LAYOUTS)}")
    check_pair(raw, refined)
    if reports is None:
        from ..analysis.artifacts import analyze

        reports = (analyze(raw, device), analyze(refined, device))
    asset = humanoid_asset()
    if not asset.is_file():
        raise InputError(asset, "character asset not found")
    layer = _author(raw, refined, reports, layout, asset, device)
    with atomic_path(path) as tmp:
        if not layer.Export(str(tmp)):
            raise OSError(f"{path}: USD could not write the layer")
    return path


def check_pair(raw: Clip, refined: Clip) -> None:
    """InputError unless the two clips can be shown together: same fps, frames and number of characters."""
    raw.validate()
    refined.validate()
    where = refined.source or raw.source
    if abs(raw.fps - refined.fps) > 1e-9:
        raise InputError(where, f"raw is {raw.fps:g} fps, refined {refined.fps:g} fps: they must match")
    if raw.frames != refined.frames:
        raise InputError(where, f"raw has {raw.frames} frames, refined {refined.frames}: they must match")
    if len(raw.characters) != len(refined.characters):
        raise InputError(where, f"raw has {len(raw.characters)} characters, refined {len(refined.characters)}")


def side_offset(raw: Clip, refined: Clip, device: str | None = None) -> float:
    """How far (m, along +Y) the refined clip moves in the side layout: its reach clears the raw's by a margin."""
    raw_y = np.concatenate([body_transforms(m, device)[0][..., 1].ravel() for m in raw.characters])
    ref_y = np.concatenate([body_transforms(m, device)[0][..., 1].ravel() for m in refined.characters])
    arm = 0.1  # the hand spheres (0.04 m) reach past the hand origins
    return float(np.ceil((raw_y.max() - ref_y.min() + 2 * arm + SIDE_MARGIN_M) * 10.0) / 10.0)


def _author(raw: Clip, refined: Clip, reports, layout: str, asset: Path, device) -> Sdf.Layer:
    layer, stage = new_animation_stage(raw.fps, raw.frames, REVIEW_PRIM)

    offsets = {"raw": np.zeros(3), "refined": np.zeros(3)}
    if layout == "side":
        offsets["refined"] = np.array([0.0, side_offset(raw, refined, device), 0.0])
    samples: list[tuple[Sdf.Path, list]] = []
    pelvis_tracks, worst = [], {}
    char_paths = []
    for (role, group), clip, report in zip(ROLES, (raw, refined), reports):
        gpath = f"{REVIEW_PRIM}/{group}"
        g = UsdGeom.Xform.Define(stage, gpath)
        if offsets[role].any():
            g.AddTranslateOp().Set(Gf.Vec3d(*offsets[role]))
        for c, motion in enumerate(clip.characters):
            prim_name = f"{motion.name}_{role}"
            cpath = f"{gpath}/{prim_name}"
            char_paths.append(cpath)
            color = role_color(role, c)
            pos_b, rot_b = body_transforms(motion, device)
            pelvis_tracks.append(pos_b[:, 0] + offsets[role])
            samples += author_character_animation(stage, cpath, motion)
            metrics, frames_list = _author_metrics(stage.GetPrimAtPath(cpath), motion.name, report, c)
            samples += metrics
            worst.setdefault(role, {})[motion.name] = Vt.IntArray(frames_list)
            samples += _author_shapes(stage, f"{gpath}/{prim_name}_shapes", motion, (pos_b, rot_b), color)
        for i, prop in enumerate(clip.props):
            samples += _author_prop(stage, f"{gpath}/{prop.name}_{role}", prop,
                                    role_color(role, len(clip.characters) + i))
    samples += _author_camera(stage, f"{REVIEW_PRIM}/Camera", np.mean(pelvis_tracks, axis=0), raw.fps)
    layer.customLayerData = {"warpclean": {
        "kind": "review", "formatVersion": 1, "layout": layout, "raw": raw.name, "refined": refined.name,
        "rawSource": str(raw.source or ""), "refinedSource": str(refined.source or ""),
        "sideOffset_m": float(offsets["refined"][1]), "worstPenetrationFrames": worst}}
    with Sdf.ChangeBlock():
        for attr_path, values in samples:
            for i, v in enumerate(values):
                layer.SetTimeSample(attr_path, float(i), v)
    del stage
    embed_characters(layer, char_paths, asset)  # the character travels with the stage
    return layer


def worst_penetration_frames(report, c: int, count: int = WORST_FRAMES) -> tuple[list[int], list[str]]:
    """The deepest self-penetration peaks of character c (deepest first) and their body pairs."""
    from ..analysis.plots import find_peaks

    rho = report.self_penetration_m[:, c]
    gap = max(1, int(round(0.25 * report.fps)))
    peaks = sorted(find_peaks(rho, 0.0, gap, count), key=lambda f: -rho[f])
    pairs = []
    for f in peaks:
        name = report.pair_name(int(report.self_worst_pair[f, c]))
        pairs.append(f"{name[1]}-{name[3]}" if name else "")
    return peaks, pairs


def _author_metrics(prim: Usd.Prim, name: str, report, c: int) -> tuple[list, list[int]]:
    """Per-frame analysis values as time-sampled attributes on the character prim."""
    tn = Sdf.ValueTypeNames
    feet = [f for f, (cname, _) in enumerate(report.foot_names) if cname == name]
    prim.CreateAttribute("warpclean:character", tn.String, custom=True).Set(name)
    prim.CreateAttribute("warpclean:feet", tn.TokenArray, custom=True, variability=Sdf.VariabilityUniform).Set(
        [report.foot_names[f][1] for f in feet])
    frames, pairs = worst_penetration_frames(report, c)
    prim.CreateAttribute("warpclean:worstPenetrationFrames", tn.IntArray, custom=True,
                         variability=Sdf.VariabilityUniform).Set(frames)
    prim.CreateAttribute("warpclean:worstPenetrationPairs", tn.StringArray, custom=True,
                         variability=Sdf.VariabilityUniform).Set(pairs)
    attr = lambda n, ty: prim.CreateAttribute(n, ty, custom=True).GetPath()  # noqa: E731
    contact = report.foot_stance[:, feet].astype(np.int32)
    speed = report.foot_speed_m_s[:, feet].astype(np.float32)
    return [(attr("warpclean:penetration_m", tn.Float), [float(x) for x in report.self_penetration_m[:, c]]),
            (attr("warpclean:lowestPoint_m", tn.Float), [float(x) for x in report.lowest_point_m[:, c]]),
            (attr("warpclean:footContact", tn.IntArray), [Vt.IntArray.FromNumpy(r) for r in contact]),
            (attr("warpclean:footSpeed_m_s", tn.FloatArray), [Vt.FloatArray.FromNumpy(r) for r in speed])], frames


def _author_shapes(stage: Usd.Stage, spath: str, motion, body_pose, color) -> list:
    """One animated Xform per body holding its collision shapes as UsdGeom gprims in `color`."""
    ch = motion.character
    pos_b, rot_b = body_pose
    UsdGeom.Xform.Define(stage, spath)
    frames, _, _ = motion_shapes_w(motion, body_pose=body_pose)
    samples = []
    display = Vt.Vec3fArray([Gf.Vec3f(*color)])
    for b, body in enumerate(ch.bodies):
        xf = UsdGeom.Xform.Define(stage, f"{spath}/{body.name}")
        tr, orient = xf.AddTranslateOp(), xf.AddOrientOp()
        samples += [(tr.GetAttr().GetPath(), [Gf.Vec3d(*map(float, p)) for p in pos_b[:, b]]),
                    (orient.GetAttr().GetPath(), [_quatf(q) for q in rot_b[:, b]])]
    for sf in frames:
        s = sf.shape
        gpath = f"{spath}/{ch.bodies[sf.body].name}/{s.name}"
        if s.kind == "sphere":
            g = UsdGeom.Sphere.Define(stage, gpath)
            g.CreateRadiusAttr(s.radius)
            g.CreateExtentAttr(_extent([s.radius] * 3))
        elif s.kind == "capsule":
            g = UsdGeom.Capsule.Define(stage, gpath)
            g.CreateAxisAttr(UsdGeom.Tokens.z)
            g.CreateHeightAttr(sf.capsule_height)
            g.CreateRadiusAttr(s.radius)
            g.CreateExtentAttr(_extent([s.radius, s.radius, s.radius + 0.5 * sf.capsule_height]))
        elif s.kind == "box":
            g = UsdGeom.Cube.Define(stage, gpath)
            g.CreateSizeAttr(2.0)
            g.CreateExtentAttr(_extent([1.0] * 3))
        else:
            raise ValueError(f"unknown shape kind {s.kind!r}")
        g.AddTranslateOp().Set(Gf.Vec3d(*map(float, sf.pos_b)))
        if quat.angle(sf.rot_b) > 1e-12:
            g.AddOrientOp().Set(_quatf(sf.rot_b))
        if s.kind == "box":
            g.AddScaleOp().Set(Gf.Vec3f(*map(float, s.half_extents)))
        g.CreateDisplayColorAttr(display)
    return samples


def _author_prop(stage: Usd.Stage, path: str, prop, color) -> list:
    """A prop as a plain Sphere (no physics schemas: a DCC should not simulate the review) following its track."""
    g = UsdGeom.Sphere.Define(stage, path)
    g.CreateRadiusAttr(float(prop.radius))
    g.CreateExtentAttr(_extent([prop.radius] * 3))
    g.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*color)]))
    tr, orient = g.AddTranslateOp(), g.AddOrientOp()
    return [(tr.GetAttr().GetPath(), [Gf.Vec3d(*map(float, p)) for p in prop.pos_w]),
            (orient.GetAttr().GetPath(), [_quatf(q) for q in prop.rot_w])]


def _extent(half) -> Vt.Vec3fArray:
    return Vt.Vec3fArray([Gf.Vec3f(*(-float(h) for h in half)), Gf.Vec3f(*map(float, half))])


def _quatf(q: np.ndarray) -> Gf.Quatf:
    return Gf.Quatf(float(q[3]), float(q[0]), float(q[1]), float(q[2]))


def camera_track(target: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Camera positions [T, 3] and rotations [T, 4] (x y z w; USD cameras look down -Z, +Y up) that follow
    `target` [T, 3] (smoothed over CAMERA_SMOOTH_S) from a fixed direction."""
    k = max(1, int(round(CAMERA_SMOOTH_S * fps)) | 1)
    pad = np.pad(target, ((k // 2, k // 2), (0, 0)), mode="edge")
    kernel = np.ones(k) / k
    smooth = np.stack([np.convolve(pad[:, i], kernel, mode="valid") for i in range(3)], axis=1)
    az = np.radians(CAMERA_AZIMUTH_DEG)
    eye = smooth + np.array([CAMERA_DISTANCE_M * np.cos(az), CAMERA_DISTANCE_M * np.sin(az), CAMERA_HEIGHT_M])
    forward = smooth - eye
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    up = np.cross(right, forward)
    mats = np.stack([right, up, -forward], axis=-1)  # columns: camera X, Y, Z in world
    return eye, quat.from_matrix(mats)


def _author_camera(stage: Usd.Stage, path: str, target: np.ndarray, fps: float) -> list:
    cam = UsdGeom.Camera.Define(stage, path)
    cam.CreateFocalLengthAttr(35.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(24.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.05, 200.0))
    eye, rot = camera_track(target, fps)
    tr, orient = cam.AddTranslateOp(), cam.AddOrientOp()
    return [(tr.GetAttr().GetPath(), [Gf.Vec3d(*map(float, p)) for p in eye]),
            (orient.GetAttr().GetPath(), [_quatf(q) for q in rot])]


# ------------------------------------------------------------------------------------------------------------ read


def read_review_stage(path: str | os.PathLike) -> tuple[Clip, Clip]:
    """The raw and the refined clip of a review stage, as `load_clip` reads its skeletons (side offset removed)."""
    from ..io.usd_clip import load_clip

    path = Path(path)
    whole = load_clip(path)
    layer = Sdf.Layer.FindOrOpen(str(path))
    info = dict(layer.customLayerData.get("warpclean", {})) if layer else {}
    if info.get("kind") != "review":
        raise InputError(path, "not a warpclean review stage (customLayerData warpclean.kind is not 'review')")
    shift = np.array([0.0, float(info.get("sideOffset_m", 0.0)), 0.0])
    out = []
    for role, _ in ROLES:
        suffix = f"_{role}"
        motions = []
        for m in whole.characters:
            if m.name.endswith(suffix):
                m = m.copy()
                m.name = m.name[: -len(suffix)]
                if role == "refined":
                    m.root_pos_w = m.root_pos_w - shift
                motions.append(m)
        if not motions:
            raise InputError(path, f"review stage has no {role} character")
        out.append(Clip(whole.fps, motions, name=str(info.get(role, role)), source=str(path)).validate())
    return out[0], out[1]
