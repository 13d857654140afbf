"""Prop trajectories from files (a CSV of ball positions, or a USD stage with a prop) onto a clip's frames.

CSV: a header `time_s,x,y,z` then one row per sample: seconds from the clip's first frame, the ball's centre in
world, metres, Z up (the orientation is identity). USD: a Sphere directly under /Clip/Props (our clip format), else
any Sphere with PhysicsRigidBodyAPI; its world transform is read at each of its time samples, time code / fps =
seconds (time code 0 = the clip's first frame). A USD prop brings its radius, mass and physics material; the
`radius` / `mass` arguments (--prop-radius, --prop-mass) replace them, and a CSV needs both.

Resampling onto the clip: frame k at k / fps, positions linear and rotations SLERP between the two neighbouring
samples; before the first and after the last sample the end values are held (a ball at rest before its flight).
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from .. import quat
from ..clip import Clip, Prop
from ..errors import InputError
from .usd_clip import (USD_SUFFIXES, open_stage, prop_prims, prop_sample_times, read_prop, stage_fps,
                       turn_prop_z_up, z_up_rotation)

CSV_COLUMNS = ("time_s", "x", "y", "z")
DEFAULT_NAME = "Ball"


def read_csv_trajectory(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Sample times [N] (s, strictly increasing) and centres [N, 3] (m) of a `time_s,x,y,z` CSV."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError:
        raise InputError(path, "not a text CSV file") from None
    rows = [(i + 1, r) for i, r in enumerate(rows) if any(c.strip() for c in r)]
    if not rows or tuple(c.strip().lower() for c in rows[0][1]) != CSV_COLUMNS:
        raise InputError(path, f"the first line must be the header {','.join(CSV_COLUMNS)}")
    if len(rows) < 2:
        raise InputError(path, "no samples after the header")
    values = np.empty((len(rows) - 1, 4))
    for k, (line, row) in enumerate(rows[1:]):
        if len(row) != 4:
            raise InputError(path, f"line {line}: expected 4 values ({','.join(CSV_COLUMNS)}), got {len(row)}")
        try:
            values[k] = [float(c) for c in row]
        except ValueError:
            raise InputError(path, f"line {line}: not a number in {','.join(row)!r}") from None
        if not np.isfinite(values[k]).all():
            raise InputError(path, f"line {line}: non-finite value (NaN or inf) in the trajectory")
    t = values[:, 0]
    if (np.diff(t) <= 0).any():
        line = rows[1 + int(np.argmax(np.diff(t) <= 0)) + 1][0]
        raise InputError(path, f"line {line}: time_s does not increase")
    return t, values[:, 1:]


def read_usd_prop(path: Path, radius: float | None, mass: float | None, name: str | None) -> tuple[Prop, np.ndarray]:
    """The prop of a USD file at its own samples, and those samples' times [N] (s)."""
    from pxr import UsdGeom, UsdPhysics

    stage = open_stage(path)
    prims = prop_prims(stage) or [p for p in stage.Traverse()
                                  if p.IsA(UsdGeom.Sphere) and p.HasAPI(UsdPhysics.RigidBodyAPI)]
    if not prims:
        raise InputError(path, "no prop: no Sphere under /Clip/Props nor a Sphere with PhysicsRigidBodyAPI")
    if len(prims) > 1:
        chosen = [p for p in prims if p.GetName() == name]
        if not chosen:
            names = ", ".join(p.GetName() for p in prims)
            raise InputError(path, f"{len(prims)} props ({names}): choose one with --prop-name")
        prims = chosen
    tc = prop_sample_times(prims[0])
    if tc.size == 0:
        tc = np.array([0.0])
    prop = read_prop(path, prims[0], tc, float(UsdGeom.GetStageMetersPerUnit(stage)), radius, mass)
    up = z_up_rotation(stage)
    if up is not None:  # a Y-up stage (Blender, Maya): its ball is turned to our Z up, as load_clip turns a clip
        turn_prop_z_up(prop, up)
    return prop, tc / stage_fps(stage, path)


def resample_onto(times_s: np.ndarray, pos: np.ndarray, rot: np.ndarray, fps: float,
                  frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions [frames, 3] and rotations [frames, 4] at k / fps from samples at `times_s`, ends held."""
    tq = np.arange(frames) / fps
    if times_s.size == 1:
        return np.repeat(pos[:1], frames, 0), np.repeat(quat.normalize(rot[:1]), frames, 0)
    out_pos = np.stack([np.interp(tq, times_s, pos[:, i]) for i in range(3)], axis=1)
    i1 = np.clip(np.searchsorted(times_s, tq, side="right"), 1, times_s.size - 1)
    i0 = i1 - 1
    w = np.clip((tq - times_s[i0]) / (times_s[i1] - times_s[i0]), 0.0, 1.0)
    return out_pos, quat.slerp(rot[i0], rot[i1], w)


def _positive(value: float | None, flag: str, path: Path) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise InputError(path, f"{flag} {value:g}: must be a positive number")
    return None if value is None else float(value)


def load_prop(src: str | os.PathLike, fps: float, frames: int, radius: float | None = None,
              mass: float | None = None, name: str | None = None) -> Prop:
    """The prop of `src` (CSV or USD) resampled onto `frames` frames at `fps`.

    radius (m), mass (kg): required for a CSV; for a USD file they replace the file's values. name: the prop's
    name (default: the USD prim's name, or "Ball"); for a USD file with several props, also which one.
    Raises InputError naming the file for a missing or malformed file, a missing radius or mass, or NaNs.
    """
    path = Path(src)
    if not path.exists():
        raise InputError(path, "prop file not found")
    if not path.is_file():
        raise InputError(path, "prop file is not a file")
    radius, mass = _positive(radius, "--prop-radius", path), _positive(mass, "--prop-mass", path)
    if path.suffix.lower() in USD_SUFFIXES:
        prop, times = read_usd_prop(path, radius, mass, name)
        pos, rot = resample_onto(times, prop.pos_w, prop.rot_w, fps, frames)
        out = Prop(name or prop.name, prop.radius, prop.mass, pos, rot, prop.friction, prop.restitution)
    elif path.suffix.lower() == ".csv":
        missing = [flag for flag, v in (("--prop-radius", radius), ("--prop-mass", mass)) if v is None]
        if missing:
            raise InputError(path, f"a CSV prop needs {' and '.join(missing)} (the file has positions only)")
        times, centres = read_csv_trajectory(path)
        pos, rot = resample_onto(times, centres, quat.identity((times.size,)), fps, frames)
        out = Prop(name or DEFAULT_NAME, radius, mass, pos, rot)
    else:
        raise InputError(path, f"unknown prop file type (expected .csv or {', '.join(USD_SUFFIXES)})")
    return out


def attach_prop(clip: Clip, src: str | os.PathLike | None, radius: float | None = None, mass: float | None = None,
                name: str | None = None) -> Clip:
    """`clip` with the prop of `src` added (resampled onto its frames), validated; `clip` itself when src is None.

    Raises InputError if radius, mass or name are given without src, or for a prop the clip already has.
    """
    if src is None:
        if radius is not None or mass is not None or name is not None:
            raise InputError(clip.source, "--prop-radius, --prop-mass and --prop-name need --prop FILE")
        return clip
    prop = load_prop(src, clip.fps, clip.frames, radius, mass, name)
    if any(p.name == prop.name for p in clip.props):
        raise InputError(src, f"the clip already has a prop named {prop.name!r} (choose another with --prop-name)")
    out = clip.copy()
    out.props.append(prop)
    out.meta.setdefault("props", {})[prop.name] = {"source": os.fspath(src)}
    try:
        return out.validate()
    except InputError as err:
        raise InputError(src, err.problem) from None
