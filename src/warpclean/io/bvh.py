"""BVH (Biovision Hierarchy) files: parse any skeleton, write one, and forward kinematics in the file's own axes.

This module knows nothing about warpclean's humanoid: it reads and writes skeletons, channels and frames. Axis
conventions, units and joint mapping belong to the importer and to `retarget`.

Semantics used (those of the common readers, Blender's among them):
- A joint's OFFSET is its origin in its parent's frame; its rotation channels rotate its children.
- Rotation channels compose in the order listed, intrinsically: "Zrotation Xrotation Yrotation" is Rz * Rx * Ry.
  Angles are in degrees.
- Position channels, where a joint has them, are its local translation and replace its OFFSET (the root's
  Xposition... are its position in the world).
Quaternions are x y z w, as everywhere in warpclean.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import quat
from ..errors import InputError

CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_LOOKUP = {c.lower(): c for c in CHANNEL_NAMES}


@dataclass
class BvhJoint:
    """One joint of the hierarchy. offset in file units; channels as listed in the file; end_site: the offset of
    its first End Site child (a leaf's tip), or None."""

    name: str
    parent: int  # index into BvhMotion.joints, -1 for the root
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    end_site: np.ndarray | None = None

    @property
    def rotation_order(self) -> str:
        """Rotation channels as an order string ("zxy"), "" when the joint has none."""
        return "".join(c[0].lower() for c in self.channels if c.endswith("rotation"))


@dataclass
class BvhMotion:
    """A parsed BVH: the joints (parents before children), the frame time (s) and the raw channel values [T, C]."""

    joints: list[BvhJoint]
    frame_time: float
    values: np.ndarray
    source: str | None = None

    @property
    def frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def parents(self) -> np.ndarray:
        return np.array([j.parent for j in self.joints], dtype=np.int64)

    def channel_columns(self) -> list[list[int]]:
        """Per joint, the columns of `values` that hold its channels (in its channel order)."""
        cols, c = [], 0
        for j in self.joints:
            cols.append(list(range(c, c + len(j.channels))))
            c += len(j.channels)
        return cols

    def children(self, index: int) -> list[int]:
        return [i for i, j in enumerate(self.joints) if j.parent == index]

    def descendants(self, index: int) -> list[int]:
        """All joints below `index` (not including it), in file order."""
        out, stack = [], self.children(index)
        while stack:
            i = stack.pop(0)
            out.append(i)
            stack = self.children(i) + stack
        return sorted(out)

    def trimmed(self, start: int | None, end: int | None) -> "BvhMotion":
        """Frames [start, end) (Python slice semantics, 0-based, end exclusive)."""
        return BvhMotion(self.joints, self.frame_time, self.values[start:end], self.source)

    def local_rotations(self) -> np.ndarray:
        """[T, J, 4] each joint's rotation in its parent's frame, from its rotation channels."""
        t = self.frames
        out = quat.identity((t, len(self.joints)))
        for j, (joint, cols) in enumerate(zip(self.joints, self.channel_columns())):
            rot_cols = [c for c, name in zip(cols, joint.channels) if name.endswith("rotation")]
            if rot_cols:
                angles = np.radians(self.values[:, rot_cols])
                out[:, j] = quat.from_euler(angles, joint.rotation_order)
        return out

    def local_translations(self) -> np.ndarray:
        """[T, J, 3] each joint's origin in its parent's frame: its OFFSET, or its position channels."""
        t = self.frames
        out = np.broadcast_to(np.array([j.offset for j in self.joints]), (t, len(self.joints), 3)).copy()
        for j, (joint, cols) in enumerate(zip(self.joints, self.channel_columns())):
            for c, name in zip(cols, joint.channels):
                if name.endswith("position"):
                    out[:, j, "XYZ".index(name[0])] = self.values[:, c]
        return out

    def world_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions [T, J, 3] and rotations [T, J, 4] of every joint, every frame, in file units and axes."""
        local_r, local_t = self.local_rotations(), self.local_translations()
        pos, rot = np.zeros_like(local_t), np.zeros_like(local_r)
        for j, joint in enumerate(self.joints):
            p = joint.parent
            if p < 0:
                pos[:, j], rot[:, j] = local_t[:, j], local_r[:, j]
            else:
                pos[:, j] = pos[:, p] + quat.rotate(rot[:, p], local_t[:, j])
                rot[:, j] = quat.mul(rot[:, p], local_r[:, j])
        return pos, rot

    def rest_positions(self) -> np.ndarray:
        """[J, 3] joint origins in the zero pose (all rotations zero, OFFSETs only, root at its OFFSET)."""
        pos = np.zeros((len(self.joints), 3))
        for j, joint in enumerate(self.joints):
            pos[j] = (pos[joint.parent] if joint.parent >= 0 else 0.0) + joint.offset
        return pos


# ---------------------------------------------------------------------------------------------------- parsing


class _Lines:
    """Non-empty lines as (line number, tokens), tolerant of CRLF, tabs and repeated spaces."""

    def __init__(self, text: str, path: str):
        self.path = path
        self.items = [(n, line.split()) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]
        self.i = 0

    def peek(self) -> tuple[int, list[str]] | None:
        return self.items[self.i] if self.i < len(self.items) else None

    def next(self, what: str) -> tuple[int, list[str]]:
        item = self.peek()
        if item is None:
            raise InputError(self.path, f"file ends early (expected {what})")
        self.i += 1
        return item

    def error(self, line: int, problem: str) -> InputError:
        return InputError(self.path, f"line {line}: {problem}")


def _number(lines: _Lines, line: int, token: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise lines.error(line, f"{token!r} is not a number") from None
    if not math.isfinite(value):
        raise lines.error(line, f"non-finite value {token!r}")
    return value


def _offset(lines: _Lines) -> np.ndarray:
    n, tok = lines.next("OFFSET")
    if tok[0].upper() != "OFFSET" or len(tok) != 4:
        raise lines.error(n, f"expected 'OFFSET x y z', got {' '.join(tok)!r}")
    return np.array([_number(lines, n, t) for t in tok[1:]])


def _expect(lines: _Lines, token: str) -> None:
    n, tok = lines.next(f"'{token}'")
    if tok != [token]:
        raise lines.error(n, f"expected '{token}', got {' '.join(tok)!r}")


def _parse_joint(lines: _Lines, joints: list[BvhJoint], name: str, parent: int) -> None:
    """Parse the block after 'ROOT name' / 'JOINT name' (from its '{' to its '}')."""
    _expect(lines, "{")
    joint = BvhJoint(name, parent, _offset(lines))
    index = len(joints)
    joints.append(joint)
    n, tok = lines.next("CHANNELS or '}'")
    if tok[0].upper() == "CHANNELS":
        try:
            count = int(tok[1])
        except (IndexError, ValueError):
            raise lines.error(n, "CHANNELS needs a count") from None
        names = tok[2:]
        if len(names) != count:
            raise lines.error(n, f"CHANNELS says {count} but lists {len(names)}")
        for c in names:
            if c.lower() not in _CHANNEL_LOOKUP:
                raise lines.error(n, f"unknown channel {c!r}")
        joint.channels = [_CHANNEL_LOOKUP[c.lower()] for c in names]
        if len(set(joint.channels)) != len(joint.channels):
            raise lines.error(n, f"joint {name!r} repeats a channel")
        n, tok = lines.next("JOINT, End Site or '}'")
    while tok != ["}"]:
        key = tok[0].upper()
        if key == "JOINT":
            if len(tok) < 2:
                raise lines.error(n, "JOINT needs a name")
            _parse_joint(lines, joints, " ".join(tok[1:]), index)
        elif key == "END":
            _expect(lines, "{")
            site = _offset(lines)
            if joint.end_site is None:
                joint.end_site = site
            _expect(lines, "}")
        else:
            raise lines.error(n, f"expected JOINT, End Site or '}}', got {' '.join(tok)!r}")
        n, tok = lines.next(f"'}}' closing joint {name!r}")


def parse_bvh(text: str, source: str | os.PathLike | None = None) -> BvhMotion:
    """Parse BVH text. Raises InputError naming `source` and the line for any structural or numeric problem."""
    path = os.fspath(source) if source is not None else "<bvh>"
    lines = _Lines(text, path)
    n, tok = lines.next("HIERARCHY")
    if tok != ["HIERARCHY"]:
        raise lines.error(n, "not a BVH file (expected HIERARCHY)")
    n, tok = lines.next("ROOT")
    if tok[0].upper() != "ROOT" or len(tok) < 2:
        raise lines.error(n, f"expected 'ROOT name', got {' '.join(tok)!r}")
    joints: list[BvhJoint] = []
    _parse_joint(lines, joints, " ".join(tok[1:]), -1)
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        dup = next(x for x in names if names.count(x) > 1)
        raise InputError(path, f"joint name {dup!r} appears twice")

    n, tok = lines.next("MOTION")
    if tok[0].upper() == "ROOT":
        raise lines.error(n, "more than one ROOT is not supported")
    if tok != ["MOTION"]:
        raise lines.error(n, f"expected MOTION, got {' '.join(tok)!r}")
    n, tok = lines.next("Frames:")
    if len(tok) != 2 or tok[0].lower() != "frames:":
        raise lines.error(n, f"expected 'Frames: N', got {' '.join(tok)!r}")
    try:
        frames = int(tok[1])
    except ValueError:
        raise lines.error(n, f"frame count {tok[1]!r} is not an integer") from None
    if frames <= 0:
        raise lines.error(n, "zero frames")
    n, tok = lines.next("Frame Time:")
    if len(tok) != 3 or [t.lower() for t in tok[:2]] != ["frame", "time:"]:
        raise lines.error(n, f"expected 'Frame Time: seconds', got {' '.join(tok)!r}")
    frame_time = _number(lines, n, tok[2])
    if frame_time <= 0:
        raise lines.error(n, f"Frame Time {tok[2]} must be positive")

    n_channels = sum(len(j.channels) for j in joints)
    rows = lines.items[lines.i:]
    if len(rows) < frames:
        raise InputError(path, f"file ends after {len(rows)} of {frames} frames (truncated?)")
    if len(rows) > frames:
        raise lines.error(rows[frames][0], f"more frame lines than 'Frames: {frames}'")
    values = np.empty((frames, n_channels))
    for f, (n, tok) in enumerate(rows):
        if len(tok) != n_channels:
            raise lines.error(n, f"frame {f} has {len(tok)} values, the hierarchy has {n_channels} channels")
        try:
            values[f] = np.array(tok, dtype=np.float64)
        except ValueError:
            bad = next(t for t in tok if not _is_float(t))
            raise lines.error(n, f"{bad!r} is not a number") from None
        if not np.isfinite(values[f]).all():
            raise lines.error(n, f"non-finite value in frame {f}")
    return BvhMotion(joints, frame_time, values, path)


def _is_float(token: str) -> bool:
    try:
        float(token)
        return True
    except ValueError:
        return False


def read_bvh(path: str | os.PathLike) -> BvhMotion:
    """Read and parse a BVH file (InputError on a missing, unreadable or malformed file)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found" if not path.exists() else "not a file")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise InputError(path, f"cannot read: {err.strerror}") from None
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):  # UTF-16 with a BOM (Windows tools, PowerShell's '>' redirect)
        try:
            text = data.decode("utf-16")
        except UnicodeDecodeError as err:
            raise InputError(path, f"cannot read: UTF-16 BOM but {err.reason}") from None
    else:
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError:
            text = data.decode("latin-1")  # decodes every byte; a non-BVH then fails on its first line
    return parse_bvh(text, path)


# ---------------------------------------------------------------------------------------------------- writing


def format_bvh(motion: BvhMotion, decimals: int = 6) -> str:
    """BVH text for `motion` (tabs for indentation, one frame per line, Frame Time with 9 decimals).

    The file lists joints depth first; when `motion.joints` are in another (still topological) order, the channel
    columns are reordered to match, so the file reads back as the same motion."""
    out = ["HIERARCHY"]
    kids = {i: motion.children(i) for i in range(len(motion.joints))}
    order: list[int] = []

    def vec(v) -> str:
        return " ".join(f"{x:.{decimals}f}" for x in v)

    def emit(i: int, depth: int) -> None:
        j, pad = motion.joints[i], "\t" * depth
        order.append(i)
        out.append(f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        out.append(pad + "{")
        out.append(f"{pad}\tOFFSET {vec(j.offset)}")
        out.append(f"{pad}\tCHANNELS {len(j.channels)} {' '.join(j.channels)}".rstrip())
        for k in kids[i]:
            emit(k, depth + 1)
        if j.end_site is not None:
            out.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {vec(j.end_site)}", f"{pad}\t}}"])
        out.append(pad + "}")

    roots = [i for i, j in enumerate(motion.joints) if j.parent < 0]
    if len(roots) != 1:
        raise ValueError(f"a BVH has one root, this motion has {len(roots)}")
    emit(roots[0], 0)
    cols = motion.channel_columns()
    values = motion.values[:, [c for i in order for c in cols[i]]]
    out += ["MOTION", f"Frames: {motion.frames}", f"Frame Time: {motion.frame_time:.9f}"]
    fmt = f"%.{decimals}f"
    out += [" ".join(fmt % x for x in row) for row in values]
    return "\n".join(out) + "\n"
