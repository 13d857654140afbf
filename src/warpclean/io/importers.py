"""Bring motion files in as Clips (DeepMimic JSON, BVH or UsdSkel animation of any skeleton) and write our clips
out as BVH.

A UsdSkel file (.usd/.usda/.usdc/.usdz from Blender, Maya, Houdini, a mocap vendor) is read by `usd_skel` as the
BvhMotion its rig would be in a BVH (zero pose = its rest pose) and retargeted like one; metersPerUnit, when
authored, is the units unless --units is given. A USD file whose skeleton is ours (one of our clips) is loaded with
`load_clip` as it is (all its characters and props; --start/--end trim it; --units and --map are refused).

Our BVH (`export_bvh`), chosen for what DCCs expect of BVH:
- Y up, metres, the character facing +Z with its left along +X (CMU's and most mocap BVH's convention). Our axes map
  as BVH X = our Y, BVH Y = our Z, BVH Z = our X (a rotation, no mirror).
- Joints are our bodies (names, tree and rest offsets; rest pose = our T-pose), hands included (their wrist channels
  stay zero); End Sites mark the head top, hand centres and toes.
- Rotation order ZXY ("Zrotation Xrotation Yrotation"): under the axis map above that is our own X-then-Y-then-Z
  joint order, so each channel is one DOF of our spherical joints (Zrotation = our X angle, Xrotation = our Y angle,
  Yrotation = our Z angle), the same DOF the joint limits are written in. Angles are unwrapped over time.
- The root has position channels (its world position); the other joints rotation channels only. 6 decimals: 1e-6 m
  and 1e-6° (2e-8 rad), well inside the round-trip tolerance (1e-5 m, 1e-4 rad).
A BVH with our joint names, tree and offsets (in metres or another known unit) is read back as it is: no retarget,
no scaling, no grounding. Any other skeleton goes through `retarget`.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from .. import quat
from ..atomic import atomic_path, check_output_path
from ..character import HUMANOID
from ..clip import MAX_FPS, MIN_FPS, CharacterMotion, Clip
from ..errors import InputError
from .bvh import BvhJoint, BvhMotion, format_bvh, read_bvh
from .deepmimic import CHARACTER_NAME, load_deepmimic
from .retarget import KNOWN_UNITS, retarget

# v_bvh = _P @ v_ours: BVH X = our Y (left), BVH Y = our Z (up), BVH Z = our X (forward)
_P = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
_P_Q = quat.from_matrix(_P)
ROTATION_CHANNELS = ["Zrotation", "Xrotation", "Yrotation"]
ROOT_CHANNELS = ["Xposition", "Yposition", "Zposition", *ROTATION_CHANNELS]
OWN_OFFSET_TOLERANCE_M = 1e-4
USD_SKEL_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")  # read by usd_skel (imported when needed: pxr is slow)
_END_SITES = {"head": (0.0, 0.0, 0.27), "right_hand": (0.0, -0.04, 0.0), "left_hand": (0.0, 0.04, 0.0),
              "right_foot": (0.1335, 0.0, -0.05), "left_foot": (0.1335, 0.0, -0.05)}  # metres, body frame


def parse_units(value: str | float | None, source: str | os.PathLike | None = None) -> float | None:
    """'cm', 'm', 'mm', 'inch', 'ft', 'dm' or a number (metres per unit) -> metres per unit; None stays None.
    source: the file the units are for, named in the error (the one-line rule: file and problem)."""
    if value is None or isinstance(value, (int, float)):
        units = value
    else:
        text = str(value).strip().lower()
        aliases = {"in": "inch", "inches": "inch", "meter": "m", "metre": "m", "feet": "ft", "foot": "ft"}
        text = aliases.get(text, text)
        if text in KNOWN_UNITS:
            units = KNOWN_UNITS[text]
        else:
            try:
                units = float(text)
            except ValueError:
                raise InputError(source, f"--units {value!r}: expected {'|'.join(KNOWN_UNITS)} or metres per "
                                         "unit") from None
    if units is not None and not (math.isfinite(units) and units > 0):
        raise InputError(source, f"--units {value!r}: must be a positive number of metres per unit")
    return units


def _load_map(joint_map: str | os.PathLike | dict | None) -> tuple[dict | None, str | None]:
    if joint_map is None or isinstance(joint_map, dict):
        return joint_map, None
    path = Path(joint_map)
    if not path.is_file():
        raise InputError(path, "joint map file not found")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise InputError(path, f"joint map is not valid JSON: {err}") from None
    if not isinstance(data, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
        raise InputError(path, 'joint map must be a JSON object {"our_body": "their_joint", ...}')
    return data, os.fspath(path)


def _kind(path: Path) -> str:
    if not path.exists():
        raise InputError(path, "file not found")
    if not path.is_file():
        raise InputError(path, "not a file")
    with open(path, "rb") as f:
        head = f.read(256).lstrip(b"\xef\xbb\xbf \t\r\n")
    if head[:9].upper() == b"HIERARCHY":
        return "bvh"
    if head[:1] in (b"{", b"["):
        return "deepmimic"
    if head[:5] == b"#usda" or head[:8] == b"PXR-USDC" or path.suffix.lower() in USD_SKEL_SUFFIXES:
        return "usd"
    if path.suffix.lower() == ".bvh":
        return "bvh"
    if path.suffix.lower() in (".json", ".txt"):
        return "deepmimic"
    raise InputError(path, "unknown file type (expected a BVH, a UsdSkel .usd/.usda/.usdc/.usdz or a DeepMimic "
                           "JSON clip)")


def _fps(path: Path, frame_time: float) -> float:
    fps = 1.0 / frame_time
    if abs(fps - round(fps)) < 0.01:  # CMU's .0083333 s -> 120 fps
        fps = float(round(fps))
    if not (MIN_FPS < fps <= MAX_FPS):
        raise InputError(path, f"Frame Time {frame_time:g} s gives {fps:g} fps, outside ({MIN_FPS:g}, {MAX_FPS:g}]")
    return fps


def import_motion(src: str | os.PathLike, units: str | float | None = None,
                  joint_map: str | os.PathLike | dict | None = None, start: int | None = None,
                  end: int | None = None, name: str | None = None, skeleton: str | None = None) -> Clip:
    """Read a DeepMimic JSON, BVH or UsdSkel file as a Clip on our humanoid (Z up, metres).

    units: metres per source unit (or 'cm', 'inch', ...), BVH and UsdSkel only; for UsdSkel the stage's authored
    metersPerUnit when None, else (and for BVH) guessed from the hip height.
    joint_map: {our_body: their_joint} (or a JSON file of it), BVH and UsdSkel only, for rigs the name tables miss.
    start/end: keep frames [start, end) of the file (0-based, end exclusive), e.g. start=1 drops CMU's T-pose.
    skeleton: UsdSkel only, the Skeleton prim path to import (default: the first one bound to an animation).
    Messages for the user (unit guess, scale, resampling) are in clip.meta["notes"].
    """
    path = Path(src)
    kind = _kind(path)
    for label, v in (("start", start), ("end", end)):
        if v is not None and v < 0:
            raise InputError(path, f"--{label} {v}: frames count from 0")
    if skeleton is not None and kind != "usd":
        raise InputError(path, "--skeleton applies to USD files only")
    if kind == "deepmimic":
        if units is not None or joint_map is not None:
            raise InputError(path, "--units and --map apply to BVH files only (and UsdSkel files): DeepMimic "
                                   "clips are in metres, on our skeleton")
        clip = load_deepmimic(path, start, end, name)
        clip.meta["notes"] = [clip.meta["resampled"]] if "resampled" in clip.meta else []
        return clip

    units_m = parse_units(units, path)
    mapping, map_source = _load_map(joint_map)
    notes: list[str] = []
    meta: dict = {}
    if kind == "usd":
        from .usd_skel import read_usd_skel  # pxr only when a USD file comes

        skel = read_usd_skel(path, skeleton)
        if skel is None:
            if units is not None or joint_map is not None:
                raise InputError(path, "--units and --map do not apply: this is a warpclean clip (our skeleton, "
                                       "in metres)")
            return _own_usd_clip(path, start, end, name)
        bvh, fps = skel.motion, skel.fps
        if units_m is None and skel.meters_per_unit is not None:
            units_m = skel.meters_per_unit
            notes.append(f"units: {units_m:g} m per unit from the stage's metersPerUnit")
        meta.update(importer="usd_skel", **skel.to_meta())
    else:
        bvh = read_bvh(path)
        fps = _fps(path, bvh.frame_time)
        meta["importer"] = "bvh"
    total = bvh.frames
    bvh = bvh.trimmed(start, end)
    if bvh.frames == 0:
        raise InputError(path, f"zero frames after trimming to [{start}, {end}) of {total}")
    meta.update(source_frames=total, trim=[start or 0, end if end is not None else total])
    # a USD file with our skeleton was caught above (its joint paths); the rest-pose bake leaves no own-BVH layout
    own = None if mapping or kind == "usd" else own_skeleton_units(bvh, units_m)
    if own is not None:
        motion = _own_motion(bvh, own, CHARACTER_NAME)
        meta.update(own_skeleton=True, units_m=own)
        notes.append(f"units: {own:g} m per unit (warpclean's own skeleton: imported as it is, no retarget)")
    else:
        motion, info = retarget(bvh, units_m, mapping, map_source, CHARACTER_NAME)
        meta.update(own_skeleton=False, **info.to_meta())
        notes += info.messages()
    meta["notes"] = notes
    clip = Clip(fps, [motion], name or path.stem, os.fspath(path), meta=meta).validate()
    if own is None:
        notes += interpenetration_warning(clip)
    return clip


def interpenetration_warning(clip: Clip, most: float = 0.5) -> list[str]:
    """A one-line warning when a retargeted clip has a body more than 1 cm inside another on more than `most` of
    its frames: a capture's own contacts come and go, a rig mapped wrong (a head in an upper arm) stays."""
    from ..analysis.artifacts import analyze

    report = analyze(clip, "cpu")
    share = report.summary.self_penetration_frames / clip.frames
    if share <= most:
        return []
    depth = report.self_penetration_m[:, 0]
    worst = report.pair_name(int(report.self_worst_pair[int(np.argmax(depth)), 0])) or ["", "?", "", "?"]
    return [f"warning: a body is more than 1 cm inside another on {100 * share:.0f}% of the frames (worst "
            f"{worst[1]} in {worst[3]}, {100 * depth.max():.1f} cm): the rig may be mapped wrong; the joint map is "
            "in the clip's meta, --map gives another"]


def _own_usd_clip(path: Path, start: int | None, end: int | None, name: str | None) -> Clip:
    """One of our clips, loaded as it is (every character and prop), trimmed to frames [start, end)."""
    from .usd_clip import load_clip

    clip = load_clip(path)
    total = clip.frames
    clip = clip.cut(start, end)
    if clip.frames == 0:
        raise InputError(path, f"zero frames after trimming to [{start}, {end}) of {total}")
    clip.name = name or clip.name
    if start is not None or end is not None:
        # the clip's own provenance (importer, trim, joint map: what `export --onto` replays) describes the untrimmed
        # frames; kept aside so --onto refuses this clip clearly instead of replaying the wrong frames
        clip.meta = {"importer": "usd_clip", "own_skeleton": True, "source_meta": clip.meta, "source_frames": total,
                     "trim": [start or 0, end if end is not None else total]}
    clip.meta["notes"] = [f"warpclean clip: loaded as it is ({len(clip.characters)} character(s), no retarget)"]
    return clip.validate()


# ------------------------------------------------------------------------------------------------ our skeleton


def own_skeleton_units(bvh: BvhMotion, units: float | None = None) -> float | None:
    """Metres per unit if `bvh` is our own skeleton (our joint names, tree and offsets in that unit), else None.
    With `units` given only that unit is tried; otherwise metres, then the other known units."""
    if bvh.names != HUMANOID.body_names or list(bvh.parents) != list(HUMANOID.parents):
        return None
    offsets = np.array([j.offset for j in bvh.joints]) @ _P  # back to our axes (P is orthogonal)
    for u in ([units] if units is not None else [1.0, *KNOWN_UNITS.values()]):
        if np.abs(offsets[1:] * u - HUMANOID.offsets[1:]).max() < OWN_OFFSET_TOLERANCE_M:
            return float(u)
    return None


def _own_motion(bvh: BvhMotion, units: float, name: str) -> CharacterMotion:
    """Channels of our own skeleton straight into our frame (positions times `units`)."""
    rot = bvh.local_rotations()
    rot = quat.mul(quat.mul(quat.conj(_P_Q), rot), _P_Q)  # R_ours = Pᵀ R_bvh P
    root = bvh.local_translations()[:, 0] @ _P * units
    joint_rot = quat.continuous(rot)
    root_rot = joint_rot[:, 0].copy()
    joint_rot[:, 0] = quat.identity((bvh.frames,))
    return CharacterMotion(name, root, root_rot, joint_rot)


def clip_to_bvh(clip: Clip, character: str | None = None) -> BvhMotion:
    """Our skeleton and one character's motion as a BvhMotion (conventions in the module docstring)."""
    if character is None:
        if len(clip.characters) != 1:
            names = ", ".join(c.name for c in clip.characters)
            raise InputError(clip.source, f"clip has {len(clip.characters)} characters ({names}); a BVH holds one: "
                                          "choose one with --character")
        motion = clip.characters[0]
    else:
        found = [c for c in clip.characters if c.name == character]
        if not found:
            raise InputError(clip.source, f"no character {character!r} in the clip")
        motion = found[0]
    ch = motion.character
    if ch.body_names != HUMANOID.body_names:
        raise InputError(clip.source, f"character {motion.name!r} is not warpclean's humanoid")
    joints = [BvhJoint(b.name, b.parent, _P @ np.asarray(b.offset, float),
                       list(ROOT_CHANNELS if b.parent < 0 else ROTATION_CHANNELS),
                       _P @ np.asarray(_END_SITES[b.name]) if b.name in _END_SITES else None)
              for b in ch.bodies]
    rot = motion.joint_rot_b.copy()
    rot[:, 0] = motion.root_rot_w
    euler = np.unwrap(quat.to_euler_xyz(quat.continuous(rot)), axis=0)  # [T, B, 3]: our X, Y, Z angles
    values = np.concatenate([motion.root_pos_w @ _P.T, np.degrees(euler).reshape(motion.frames, -1)], axis=1)
    return BvhMotion(joints, 1.0 / clip.fps, values, clip.source)


def export_bvh(clip: Clip, path: str | os.PathLike, force: bool = False, character: str | None = None) -> Path:
    """Write one character of `clip` as a BVH of our skeleton (atomic; an existing file is refused unless force)."""
    path = check_output_path(path, force)
    text = format_bvh(clip_to_bvh(clip, character))
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path
