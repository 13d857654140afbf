"""Clips with several characters: place clips side by side or face to face in one clip, and check the result.

A placement moves each character of one input clip rigidly in the world and in time:
- space: p' = Rz(yaw) p + offset for the root position, q' = Rz(yaw) q for the root rotation; the yaw turns about
  the world's vertical axis through the origin (as an Xform with rotateZ, then translate, above the character would).
  Joint rotations are local to their parents and stay untouched.
- time: a shift of s seconds (or n frames) delays the input by round(s * fps) frames of the output (negative: it
  starts earlier). Shifts are relative: the output starts at the earliest shifted start ("union" span, the default)
  and every character holds its first pose before it starts and its last pose after it ends; the "overlap" span
  trims the output to the frames where every input has motion of its own (refused when there are none).
- rate: every input is resampled to the first input's fps (`retime.resample`: linear / SLERP).
- names: explicit names are kept (and must be unique); a name that appears more than once otherwise gets a suffix
  _1, _2, ... in input order, so the characters of two copies of one clip stay apart.
- props (`clip.Prop`) move and wait with their input's characters; their names are made unique the same way.

`check_characters` is the bad-input gate for multi-character clips: more characters than allowed, or characters that
start inside each other at frame 0 by more than 10 cm (inter-character rho of `analysis.analyze`), are refused.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import quat
from ..clip import CharacterMotion, Clip, Prop
from ..errors import InputError

DEFAULT_MAX_CHARACTERS = 8
START_OVERLAP_LIMIT_M = 0.10  # characters deeper inside each other than this at frame 0 are refused
SPANS = ("union", "overlap")


@dataclass(frozen=True)
class Placement:
    """Where and when one input clip's characters go in the composed clip."""

    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Translation added after the yaw, world frame, m."""
    yaw_deg: float = 0.0
    """Rotation about the world Z axis through the origin, degrees (counter-clockwise seen from above)."""
    shift_s: float = 0.0
    """Time shift, s (positive: later). Ignored when shift_frames is set."""
    shift_frames: int | None = None
    """Time shift in output frames, instead of seconds."""
    name: str | None = None
    """New name of the input's character (single-character inputs only); None keeps it (suffixed if taken)."""

    def frames_at(self, fps: float) -> int:
        """The shift in frames at `fps`."""
        return int(self.shift_frames) if self.shift_frames is not None else int(round(self.shift_s * fps))


# ---------------------------------------------------------------------------------------------- transforms


def yaw_quaternion(yaw_deg: float) -> np.ndarray:
    """Rotation about +Z by yaw_deg degrees, x y z w."""
    return quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(yaw_deg))


def place_motion(motion: CharacterMotion, offset_m=(0.0, 0.0, 0.0), yaw_deg: float = 0.0,
                 name: str | None = None) -> CharacterMotion:
    """A copy of `motion` turned by yaw_deg about world Z (through the origin), then moved by offset_m (m)."""
    q = yaw_quaternion(yaw_deg)
    out = motion.copy()
    out.root_pos_w = quat.rotate(np.broadcast_to(q, (motion.frames, 4)), motion.root_pos_w) + np.asarray(offset_m)
    out.root_rot_w = quat.normalize(quat.mul(np.broadcast_to(q, (motion.frames, 4)), motion.root_rot_w))
    if name is not None:
        out.name = name
    return out


def place_prop(prop: Prop, offset_m=(0.0, 0.0, 0.0), yaw_deg: float = 0.0, name: str | None = None) -> Prop:
    """A copy of `prop` whose trajectory is turned and moved as `place_motion` does a character's root."""
    q = np.broadcast_to(yaw_quaternion(yaw_deg), (prop.frames, 4))
    out = prop.copy()
    out.pos_w = quat.rotate(q, prop.pos_w) + np.asarray(offset_m)
    out.rot_w = quat.normalize(quat.mul(q, prop.rot_w))
    if name is not None:
        out.name = name
    return out


def _held(first: int, frames: int, length: int) -> np.ndarray:
    """Input frame shown at each of `frames` output frames: f - first, clamped to [0, length - 1]."""
    return np.clip(np.arange(frames) - first, 0, length - 1)


def retime(motion: CharacterMotion, first: int, frames: int) -> CharacterMotion:
    """`frames` output frames in which output frame f shows input frame f - first, clamped to the input's range
    (the first pose held before, the last held after)."""
    idx = _held(first, frames, motion.frames)
    return CharacterMotion(motion.name, motion.root_pos_w[idx].copy(), motion.root_rot_w[idx].copy(),
                           motion.joint_rot_b[idx].copy(), motion.character)


def retime_prop(prop: Prop, first: int, frames: int) -> Prop:
    """As `retime`, for a prop's trajectory."""
    idx = _held(first, frames, prop.frames)
    out = prop.copy()
    out.pos_w, out.rot_w = prop.pos_w[idx].copy(), prop.rot_w[idx].copy()
    return out


def unique_names(names: list[str], fixed: list[bool] | None = None) -> list[str]:
    """Names made unique: names marked `fixed` stay as given (InputError if they clash); any other name that
    appears more than once, or clashes with a fixed one, gets the first free suffix _1, _2, ... in order."""
    fixed = fixed or [False] * len(names)
    kept = [n for n, f in zip(names, fixed) if f]
    if len(set(kept)) != len(kept):
        raise InputError(None, f"character names given twice: {kept}")
    counts = {n: names.count(n) for n in names}
    taken = set(kept) | {n for n, f in zip(names, fixed) if not f and counts[n] == 1 and n not in kept}
    out = []
    for n, f in zip(names, fixed):
        if f or (counts[n] == 1 and n not in kept):
            out.append(n)
            continue
        k = 1
        while f"{n}_{k}" in taken:
            k += 1
        taken.add(f"{n}_{k}")
        out.append(f"{n}_{k}")
    return out


# ---------------------------------------------------------------------------------------------- compose


def compose_clips(clips: list[Clip], placements: list[Placement] | None = None, span: str = "union",
                  name: str | None = None) -> Clip:
    """One clip holding every character of `clips`, each input placed by its Placement (see the module docstring).

    The output has the first clip's fps. meta["composed"] records, per input, its clip name and source, the
    character names (old -> new), the placement and the output frames [first, last] it has motion of its own in
    (frames in an input's own meta, kept under "meta", count that input's frames). Raises InputError on a bad span,
    a placement count that does not match, a name for a multi-character input, or an empty overlap.
    """
    if not clips:
        raise InputError(None, "nothing to compose: no input clips")
    placements = list(placements) if placements is not None else [Placement() for _ in clips]
    if len(placements) != len(clips):
        raise InputError(None, f"{len(placements)} placements for {len(clips)} clips: give one per input")
    if span not in SPANS:
        raise InputError(None, f"span {span!r}: expected one of {', '.join(SPANS)}")
    fps = float(clips[0].fps)
    from ..retime import resample

    ready = []
    for clip, pl in zip(clips, placements):
        clip.validate()
        if pl.name is not None and len(clip.characters) != 1:
            raise InputError(clip.source, f"a name renames one character; this clip has {len(clip.characters)}")
        if not all(math.isfinite(v) for v in (*pl.offset_m, pl.yaw_deg, pl.shift_s)):
            raise InputError(clip.source, f"placement has a non-finite value: {pl}")
        ready.append(clip if abs(clip.fps - fps) < 1e-9 else resample(clip, fps))

    shifts = [pl.frames_at(fps) for pl in placements]
    starts, ends = shifts, [s + c.frames for s, c in zip(shifts, ready)]
    lo, hi = (min(starts), max(ends)) if span == "union" else (max(starts), min(ends))
    if hi <= lo:
        raise InputError(None, "the shifted inputs do not overlap in time (try --span union)")

    fixed = [pl.name is not None for pl, c in zip(placements, ready) for _ in c.characters]
    wanted = [pl.name if pl.name is not None else m.name for pl, c in zip(placements, ready) for m in c.characters]
    names = unique_names(wanted, fixed)
    prop_names = unique_names([p.name for c in ready for p in c.props])
    motions, props, records, k, j = [], [], [], 0, 0
    for clip, src_clip, pl, shift in zip(ready, clips, placements, shifts):
        renamed, renamed_props = {}, {}
        for m in clip.characters:
            placed = place_motion(m, pl.offset_m, pl.yaw_deg, names[k])
            motions.append(retime(placed, shift - lo, hi - lo))
            renamed[m.name] = names[k]
            k += 1
        for p in clip.props:  # props move and wait with their clip's characters
            props.append(retime_prop(place_prop(p, pl.offset_m, pl.yaw_deg, prop_names[j]), shift - lo, hi - lo))
            renamed_props[p.name] = prop_names[j]
            j += 1
        first, last = max(shift - lo, 0), min(shift - lo + clip.frames, hi - lo) - 1
        records.append({"clip": src_clip.name, "source": None if src_clip.source is None else str(src_clip.source),
                        "characters": renamed, "props": renamed_props, "offset_m": [float(v) for v in pl.offset_m],
                        "yaw_deg": float(pl.yaw_deg), "shift_frames": int(shift), "shift_s": shift / fps,
                        "fps": float(src_clip.fps), "frames": [int(first), int(last)] if last >= first else [],
                        "meta": src_clip.meta})
    out_name = name or "+".join(c.name for c in clips)
    meta = {"composer": "warpclean compose", "span": span, "composed": records}
    return Clip(fps, motions, out_name, None, props, meta).validate()


def check_characters(clip: Clip, max_characters: int = DEFAULT_MAX_CHARACTERS, force: bool = False,
                     limit_m: float = START_OVERLAP_LIMIT_M, device: str | None = None) -> float:
    """Refuse a clip with more than `max_characters` characters, or (unless `force`) whose characters start
    inside each other at frame 0 by more than `limit_m` (inter-character rho of `analyze`, m).

    Returns the frame-0 inter-character depth (m; 0.0 for one character). Raises InputError naming clip.source.
    """
    n = len(clip.characters)
    if max_characters < 1:
        raise InputError(None, f"--max-characters {max_characters}: must be at least 1")
    if n > max_characters:
        names = ", ".join(c.name for c in clip.characters)
        raise InputError(clip.source, f"{n} characters ({names}), more than --max-characters {max_characters}")
    if n < 2:
        return 0.0
    from ..analysis.artifacts import analyze

    first = Clip(clip.fps, [CharacterMotion(m.name, m.root_pos_w[:1], m.root_rot_w[:1], m.joint_rot_b[:1],
                                            m.character) for m in clip.characters], clip.name, clip.source)
    report = analyze(first, device)
    depth = float(report.inter_penetration_m[0])
    if depth > limit_m and not force:
        pair = report.pair_name(int(report.inter_worst_pair[0])) or ["?"] * 4
        raise InputError(clip.source, f"characters start inside each other at frame 0: {pair[0]}/{pair[1]} is "
                                      f"{depth * 100:.1f} cm inside {pair[2]}/{pair[3]} (limit "
                                      f"{limit_m * 100:.0f} cm; move them apart, or pass --force)")
    return depth


# ---------------------------------------------------------------------------------------------- arguments


def parse_offset(text: str) -> tuple[float, float, float]:
    """'X,Y,Z' in metres -> a tuple; InputError on anything else."""
    parts = str(text).split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError(None, f"--offset {text!r}: expected X,Y,Z in metres, e.g. 1.2,0,0")
    return values  # type: ignore[return-value]


def parse_yaw(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not math.isfinite(v):
        raise InputError(None, f"--yaw {text!r}: expected degrees, e.g. 180")
    return v


def parse_shift(text: str) -> tuple[float, int | None]:
    """'0.5' (seconds) or '15f' (frames) -> (seconds, frames or None); InputError on anything else."""
    s = str(text).strip().lower()
    m = re.fullmatch(r"([+-]?\d+)\s*f", s)
    if m:
        return 0.0, int(m.group(1))
    try:
        v = float(s.rstrip("s"))
    except ValueError:
        v = float("nan")
    if not math.isfinite(v):
        raise InputError(None, f"--shift {text!r}: expected seconds (0.5) or frames (15f)")
    return v, None


def placements_from_args(count: int, offsets: list[str] | None, yaws: list[str] | None,
                         shifts: list[str] | None, names: list[str] | None) -> list[Placement]:
    """Per-input placements from repeated CLI values: each option is given once per input, or not at all."""
    for flag, values in (("--offset", offsets), ("--yaw", yaws), ("--shift", shifts), ("--name", names)):
        if values and len(values) != count:
            raise InputError(None, f"{flag} given {len(values)} times for {count} inputs: give it once per input "
                                   "(in input order) or not at all")
    out = []
    for i in range(count):
        sec, frames = parse_shift(shifts[i]) if shifts else (0.0, None)
        out.append(Placement(parse_offset(offsets[i]) if offsets else (0.0, 0.0, 0.0),
                             parse_yaw(yaws[i]) if yaws else 0.0, sec, frames, names[i] if names else None))
    return out


# ---------------------------------------------------------------------------------------------- files


def compose_files(inputs: list[str | os.PathLike], output: str | os.PathLike, placements: list[Placement] | None = None,
                  span: str = "union", max_characters: int = DEFAULT_MAX_CHARACTERS, force: bool = False,
                  name: str | None = None, device: str | None = None) -> Clip:
    """What `warpclean compose` does: load USD clips, compose, check, write `output` (atomic). `force` overwrites
    an existing output and accepts characters that start inside each other."""
    from ..atomic import check_output_path
    from ..io.usd_clip import load_clip, save_clip

    check_output_path(output, force)
    clips = [load_clip(p) for p in inputs]
    clip = compose_clips(clips, placements, span, name or Path(output).stem)
    clip.source = " + ".join(os.fspath(p) for p in inputs)  # what a refusal names: the inputs, nothing is written
    check_characters(clip, max_characters, force, device=device)
    save_clip(clip, output, force=force)
    return clip


def import_sources(sources: list[str | os.PathLike], placements: list[Placement] | None = None,
                   max_characters: int = DEFAULT_MAX_CHARACTERS, force: bool = False, clip_name: str | None = None,
                   device: str | None = None, **import_args) -> Clip:
    """Import motion files (`io.importers.import_motion`, each with `import_args`) into one clip, resampled to the
    first source's fps and placed like `compose_clips`; checked by `check_characters`. One source without
    placement comes back as `import_motion` gives it. Notes for the user are in meta["notes"]."""
    from ..io.importers import import_motion

    clips = [import_motion(src, **import_args) for src in sources]
    if len(clips) == 1:  # as import_motion gives it, placed and renamed if asked (a lone shift means nothing)
        clip = clips[0]
        pl = placements[0] if placements else Placement()
        clip.characters[0] = place_motion(clip.characters[0], pl.offset_m, pl.yaw_deg, pl.name)
        if clip_name:
            clip.name = clip_name
        clip.validate()
    else:
        clip = compose_clips(clips, placements, "union", clip_name)
        clip.meta["composer"] = "warpclean import"
        notes = [f"{Path(src).name}: {n}" for src, c in zip(sources, clips) for n in c.meta.get("notes", [])]
        notes += [f"{Path(src).name}: resampled from {c.fps:g} to {clip.fps:g} fps" for src, c in zip(sources, clips)
                  if abs(c.fps - clip.fps) > 1e-9]
        clip.meta["notes"] = notes
        clip.source = " + ".join(os.fspath(s) for s in sources)
    check_characters(clip, max_characters, force, device=device)
    return clip
