"""The in-memory clip: what every stage of warpclean passes on (io -> analysis -> env -> train -> review).

Conventions: Z up, metres, quaternions x y z w (Newton's order; USD's w x y z is reordered at the boundary).
Suffixes name the frame: `_w` world, `_b` the parent body's frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .character import HUMANOID, Character
from .errors import InputError

MIN_FPS, MAX_FPS = 1.0, 1000.0  # fps must lie in (1, 1000]
MAX_ROOT_DISTANCE_M = 1.0e4  # a capture volume is metres wide; a root 10 km out is a unit slip or a corrupt frame


@dataclass
class CharacterMotion:
    """One character's motion over the clip's frames.

    root_pos_w: [T, 3] pelvis origin in world, m. root_rot_w: [T, 4] pelvis orientation in world (x y z w).
    joint_rot_b: [T, B, 4] each body's rotation relative to its parent (x y z w); entry 0 (the root) is identity
    and ignored: the root's rotation is root_rot_w.
    """

    name: str
    root_pos_w: np.ndarray
    root_rot_w: np.ndarray
    joint_rot_b: np.ndarray
    character: Character = HUMANOID

    @property
    def frames(self) -> int:
        return int(self.root_pos_w.shape[0])

    def copy(self) -> "CharacterMotion":
        return CharacterMotion(self.name, self.root_pos_w.copy(), self.root_rot_w.copy(), self.joint_rot_b.copy(),
                               self.character)


@dataclass
class Prop:
    """A rigid prop (a ball) with its captured trajectory.

    radius m, mass kg, friction (Coulomb coefficient), restitution (0..1); pos_w [T, 3] centre in world, m;
    rot_w [T, 4] orientation x y z w (identity when the capture has none).
    """

    name: str
    radius: float
    mass: float
    pos_w: np.ndarray
    rot_w: np.ndarray
    friction: float = 0.8
    restitution: float = 0.5

    @property
    def frames(self) -> int:
        return int(self.pos_w.shape[0])

    def copy(self) -> "Prop":
        return Prop(self.name, self.radius, self.mass, self.pos_w.copy(), self.rot_w.copy(), self.friction,
                    self.restitution)


@dataclass
class Clip:
    """A motion clip: fps, one or more characters, optional props, and where it came from."""

    fps: float
    characters: list[CharacterMotion]
    name: str = "clip"
    source: str | None = None  # the file the clip was read from, for messages
    props: list[Prop] = field(default_factory=list)
    meta: dict = field(default_factory=dict)  # free-form provenance (importer, corruptions applied, ...)
    asset: str | None = None  # the character asset the clip's characters reference; None: warpclean's humanoid
    start_time_code: float = 0.0  # time code of frame 0 in the file read (a DCC export may start elsewhere)

    @property
    def frames(self) -> int:
        return self.characters[0].frames if self.characters else 0

    @property
    def duration(self) -> float:
        return self.frames / self.fps

    @property
    def frame_layout(self) -> tuple[int, float, list[str]]:
        """Frames, fps and character names: what must agree for two clips to line up frame for frame."""
        return self.frames, self.fps, [c.name for c in self.characters]

    def copy(self) -> "Clip":
        return Clip(self.fps, [c.copy() for c in self.characters], self.name, self.source,
                    [p.copy() for p in self.props], dict(self.meta), self.asset, self.start_time_code)

    def cut(self, start: int | None, end: int | None) -> "Clip":
        """A copy of frames [start, end) (Python slice bounds, None: the clip's own end) of every character and prop,
        its time code of frame 0 moved with the start."""
        keep = slice(start, end)
        out = self.copy()
        for m in out.characters:
            m.root_pos_w, m.root_rot_w, m.joint_rot_b = m.root_pos_w[keep], m.root_rot_w[keep], m.joint_rot_b[keep]
        for p in out.props:
            p.pos_w, p.rot_w = p.pos_w[keep], p.rot_w[keep]
        out.start_time_code += range(self.frames)[keep].start
        return out

    def validate(self) -> "Clip":
        """Raise InputError (naming `source`) on zero frames, absurd fps, bad shapes or non-finite values."""
        src = self.source
        if not np.isfinite(self.fps) or not (MIN_FPS < self.fps <= MAX_FPS):
            raise InputError(src, f"fps {self.fps} is outside ({MIN_FPS:g}, {MAX_FPS:g}]")
        if not self.characters:
            raise InputError(src, "clip has no characters")
        names = [c.name for c in self.characters]
        if len(set(names)) != len(names):
            raise InputError(src, f"character names are not unique: {names}")
        for c in self.characters:
            t, nb = c.frames, c.character.body_count
            if t == 0:
                raise InputError(src, f"character {c.name!r} has zero frames")
            if t != self.frames:
                raise InputError(src, f"character {c.name!r} has {t} frames, the clip {self.frames}")
            for arr, shape, label in ((c.root_pos_w, (t, 3), "root positions"), (c.root_rot_w, (t, 4), "root rotations"),
                                      (c.joint_rot_b, (t, nb, 4), "joint rotations")):
                if arr.shape != shape:
                    raise InputError(src, f"character {c.name!r}: {label} have shape {arr.shape}, expected {shape}")
                bad = ~np.isfinite(arr).all(axis=tuple(range(1, arr.ndim)))
                if bad.any():
                    raise InputError(src, f"character {c.name!r}: non-finite {label} at frame {int(np.argmax(bad))}")
            far = np.abs(c.root_pos_w).max(axis=1) > MAX_ROOT_DISTANCE_M
            if far.any():
                f = int(np.argmax(far))
                raise InputError(src, f"character {c.name!r}: root {np.abs(c.root_pos_w[f]).max():.3g} m from the "
                                      f"origin at frame {f} (more than {MAX_ROOT_DISTANCE_M:g} m: wrong units or a "
                                      "corrupt frame)")
            for arr, label in ((c.root_rot_w, "root rotations"), (c.joint_rot_b, "joint rotations")):
                n = np.linalg.norm(arr, axis=-1)
                if (np.abs(n - 1.0) > 1e-3).any():
                    f = int(np.argwhere(np.abs(n - 1.0) > 1e-3)[0][0])
                    raise InputError(src, f"character {c.name!r}: {label} are not unit quaternions (frame {f})")
        for p in self.props:
            if not (np.isfinite(p.radius) and p.radius > 0 and np.isfinite(p.mass) and p.mass > 0):
                raise InputError(src, f"prop {p.name!r} needs a positive radius and mass (got {p.radius}, {p.mass})")
            if p.pos_w.shape != (self.frames, 3) or p.rot_w.shape != (self.frames, 4):
                raise InputError(src, f"prop {p.name!r}: trajectory has {p.pos_w.shape[0]} frames, the clip "
                                      f"{self.frames}")
            bad = ~np.isfinite(p.pos_w).all(axis=1) | ~np.isfinite(p.rot_w).all(axis=1)
            if bad.any():
                raise InputError(src, f"prop {p.name!r}: non-finite trajectory at frame {int(np.argmax(bad))}")
        return self


def identity_rotations(frames: int, bodies: int) -> np.ndarray:
    q = np.zeros((frames, bodies, 4))
    q[..., 3] = 1.0
    return q


PAIR_RATIO = 0.5  # renamed characters pair by root path: the nearest base one, under half as far as the next


def pair_characters(clip: Clip, base: Clip) -> list[tuple[CharacterMotion, CharacterMotion]]:
    """(character of `clip`, the character of `base` it is) for every character of `clip`, e.g. a clip edited in a
    DCC against the clip it came from (same frames). Characters pair by skeleton (the same joints and tree), not
    by prim path: a DCC re-roots the stage and names a character after its armature (Blender:
    /root/<character>/Skeleton/Skeleton, named 'Skeleton'). Where every name is the base's, by name; one character
    each, the two; several renamed ones (a DCC may also reorder them), each with the base character whose root path
    is nearest (median distance over the frames), which must be clearly nearer than the next. InputError (naming
    `clip`) for another number of characters, a skeleton the base lacks, or a pairing the root paths cannot tell."""
    src, mine, theirs = clip.source, clip.characters, base.characters
    names, base_names = [c.name for c in mine], [c.name for c in theirs]
    if len(mine) != len(theirs):
        raise InputError(src, f"{len(mine)} character(s) {names}, the base has {len(theirs)} {base_names}: an edit "
                              "must keep the characters")
    fits = np.array([[m.character.joint_paths == b.character.joint_paths for b in theirs] for m in mine])
    for i, m in enumerate(mine):
        if not fits[i].any():
            joints = m.character.joint_paths
            raise InputError(src, f"character {m.name!r} has another skeleton than the base's characters "
                                  f"({len(joints)} joints {', '.join(joints[:3])}, ...)")
    if sorted(names) == sorted(base_names):
        by_name = {b.name: b for b in theirs}
        pairs = [(m, by_name[m.name]) for m in mine]
    elif len(mine) == 1:
        pairs = [(mine[0], theirs[0])]
    else:
        median = np.array([[np.median(np.linalg.norm(m.root_pos_w - b.root_pos_w, axis=-1)) if ok else np.inf
                            for b, ok in zip(theirs, row)] for m, row in zip(mine, fits)])
        nearest = median.argmin(axis=1)
        for i, m in enumerate(mine):
            j, k = (int(x) for x in np.argsort(median[i])[:2])
            rival = next((mine[o].name for o in range(len(mine)) if o != i and nearest[o] == j), None)
            if rival is not None or not median[i, j] < PAIR_RATIO * median[i, k]:
                why = (f"{m.name!r}'s and {rival!r}'s both lie nearest {base_names[j]!r}'s" if rival else
                       f"{m.name!r}'s lies {median[i, j]:.3g} m from {base_names[j]!r}'s and {median[i, k]:.3g} m "
                       f"from {base_names[k]!r}'s")
                raise InputError(src, f"characters {names} are named otherwise than the base's {base_names}, and "
                                      f"their root paths do not tell which is which: {why}")
        pairs = [(m, theirs[int(j)]) for m, j in zip(mine, nearest)]
    for m, b in pairs:
        if m.character.joint_paths != b.character.joint_paths:
            raise InputError(src, f"character {m.name!r} has another skeleton than the base's {b.name!r}")
    return pairs
