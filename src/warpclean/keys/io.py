"""A key layer's own USD file (`KEYS.usda`; its format: the `warpclean.keys` package docstring), and the check
that a layer fits the clip it is for."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from .. import quat
from ..atomic import atomic_path, check_output_path
from ..character import HUMANOID, Character
from ..clip import Clip
from ..errors import InputError
from .layer import FORMAT_VERSION, KEYS_PRIM, KEY_PREFIX, FRAME_TOLERANCE, KeyLayer, _joint_body, _as_joint_keys


def save_keys(layer: KeyLayer, path: str | os.PathLike, force: bool = False) -> Path:
    """Write the key layer as its own USD stage (.usda/.usdc), atomically; refuses an existing file unless force."""
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    path = check_output_path(path, force)
    if path.suffix.lower() not in (".usda", ".usdc", ".usd"):
        raise InputError(path, "output must end in .usda, .usdc or .usd")
    sdf_layer = Sdf.Layer.CreateAnonymous(".usda")
    stage = Usd.Stage.Open(sdf_layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(layer.fps)
    stage.SetFramesPerSecond(layer.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(layer.clip_frames - 1)
    root = UsdGeom.Scope.Define(stage, KEYS_PRIM).GetPrim()
    stage.SetDefaultPrim(root)
    root.SetCustomData({"warpclean": {"formatVersion": FORMAT_VERSION, "kind": "keys", "clip": layer.clip_name,
                                      "clipFrames": int(layer.clip_frames),
                                      "skeleton": Vt.StringArray(layer.character.joint_paths)}})
    for char_name, joints in layer.keys.items():
        if not Sdf.Path.IsValidIdentifier(char_name):
            raise InputError(path, f"character name {char_name!r} is not a usable USD prim name")
        prim = UsdGeom.Scope.Define(stage, f"{KEYS_PRIM}/{char_name}").GetPrim()
        for joint, k in joints.items():
            attr = prim.CreateAttribute(KEY_PREFIX + joint, Sdf.ValueTypeNames.Quatf, custom=True)
            for f, q in zip(k.frames, quat.normalize(k.rot_b)):
                attr.Set(Gf.Quatf(float(q[3]), float(q[0]), float(q[1]), float(q[2])), Usd.TimeCode(float(f)))
    with atomic_path(path) as tmp:
        if not sdf_layer.Export(str(tmp)):
            raise OSError(f"{path}: USD could not write the layer")
    return path


def load_keys(path: str | os.PathLike, character: Character = HUMANOID) -> KeyLayer:
    """Read a key layer written by `save_keys` (or by hand in the same layout). Raises InputError naming the file
    for a missing or unreadable file, a layer that is not a key layer, another skeleton, an unknown joint, a sample
    off the integer frames or a non-finite or zero rotation."""
    from ..io.usd_clip import open_stage

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "key layer not found")
    stage = open_stage(path)  # InputError for an unreadable or non-USD file, in USD's own words
    root = stage.GetDefaultPrim()
    info = root.GetCustomData().get("warpclean") if root else None
    if not info or info.get("kind") != "keys":
        raise InputError(path, "not a warpclean key layer (no default prim with warpclean keys customData)")
    skeleton = list(info.get("skeleton") or [])
    if skeleton != list(character.joint_paths):
        raise InputError(path, f"key layer is for another skeleton ({len(skeleton)} joints "
                               f"{', '.join(skeleton[:3])}...), not {character.name}'s {character.body_count} joints")
    layer = KeyLayer(float(stage.GetTimeCodesPerSecond()), int(info.get("clipFrames", 0)), {},
                     str(info.get("clip", "clip")), character, str(path))
    found: dict[str, dict[str, dict[int, np.ndarray]]] = {}
    for prim in root.GetChildren():
        for attr in prim.GetAttributes():
            name = attr.GetName()
            if not name.startswith(KEY_PREFIX):
                continue
            joint = name[len(KEY_PREFIX):]
            _joint_body(character, joint, f"{path}: {prim.GetName()}")
            if not str(attr.GetTypeName()).startswith("quat"):
                raise InputError(path, f"{attr.GetPath()} is {attr.GetTypeName()}, not a quaternion")
            times = attr.GetTimeSamples()
            if not times:
                raise InputError(path, f"{attr.GetPath()} has no time samples")
            per_joint = found.setdefault(prim.GetName(), {}).setdefault(joint, {})
            for t in times:
                if abs(t - round(t)) > FRAME_TOLERANCE:
                    raise InputError(path, f"{attr.GetPath()}: sample at time {t:g} is not on a frame")
                v = attr.Get(t)
                q = np.array([*v.GetImaginary(), v.GetReal()], np.float64)
                n = np.linalg.norm(q)
                if not np.isfinite(q).all() or n < 1e-6:
                    raise InputError(path, f"{attr.GetPath()}: rotation at frame {int(round(t))} is not a rotation")
                per_joint[int(round(t))] = q / n
    if not found:
        raise InputError(path, "key layer holds no keys")
    layer.keys = _as_joint_keys(found)
    return layer


def keys_for_clip(layer: KeyLayer, clip: Clip) -> KeyLayer:
    """`layer` with its characters paired with `clip`'s as `clip.pair_characters` pairs an edit with its base: by
    name where the clip has every name the layer keys, and one character's keys to a clip of one character whatever
    their names (keys taken against a DCC's export of the clip, which names the character after its armature). Any
    other layer comes back as it is, for `check_keys` to refuse; so does a skeleton that differs."""
    names = [c.name for c in clip.characters]
    if set(layer.keys) <= set(names) or len(layer.keys) != 1 or len(names) != 1:
        return layer
    (keys,) = layer.keys.values()
    return dataclasses.replace(layer, keys={names[0]: keys})


def check_keys(layer: KeyLayer, clip: Clip) -> None:
    """Refuse a key layer that does not fit `clip`: another skeleton or fps, unknown characters, frames outside."""
    where = layer.source
    for motion in clip.characters:
        if motion.character.joint_paths != layer.character.joint_paths:
            raise InputError(where, f"key layer's skeleton differs from character {motion.name!r}'s")
    if abs(layer.fps - clip.fps) > 1e-6:
        raise InputError(where, f"key layer is at {layer.fps:g} fps, the clip at {clip.fps:g}")
    names = [c.name for c in clip.characters]
    for char_name, joints in layer.keys.items():
        if char_name not in names:
            raise InputError(where, f"keys for character {char_name!r}, which the clip does not have "
                                    f"({', '.join(names)})")
        for joint, k in joints.items():
            if k.frames.min() < 0 or k.frames.max() >= clip.frames:
                bad = int(k.frames[(k.frames < 0) | (k.frames >= clip.frames)][0])
                raise InputError(where, f"key of {char_name}/{joint} at frame {bad} is outside the clip's frames "
                                        f"0..{clip.frames - 1}")


