"""The clips a tracking prior learns from: motion files read as warpclean clips (`io.importers.import_motion`: our
USD clips, DeepMimic JSON, BVH and UsdSkel), each character on its own, looping cycles tiled to a piece
(`edit.loop`), cut into pieces of a few seconds, with mirrored copies and copies carrying video-capture artifacts
(`edit.corrupt`), so the prior has seen floating, sliding, drifting and interpenetrating references as well as clean
ones.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..clip import Clip
from ..errors import InputError

MOTION_SUFFIXES = (".usda", ".usd", ".usdc", ".usdz", ".bvh", ".txt", ".json")
MIN_CLIP_S = 0.5  # a clip shorter than this (and not looping) is refused: an episode would hardly start


@dataclass
class TrainingSetCfg:
    piece_s: float = 4.0
    """Longer clips are cut into pieces of about this length, s (an episode never runs longer; RSI spreads the
    starts over every piece alike)."""
    min_piece_s: float = 1.0
    """A clip's last piece shorter than this joins the one before it, s."""
    mirror: bool = True
    """Add every piece mirrored left to right (`edit.mirror`)."""
    corrupted_copies: int = 1
    """Copies of every piece (and mirrored piece) with `artifacts` put in, each with its own seed."""
    artifacts: dict = field(default_factory=lambda: {"arm_penetration_m": 0.05, "root_drift_m_s": 0.3,
                                                     "float_m": 0.035, "jitter_rad": 0.02})
    """`edit.corrupt.CorruptConfig` fields of the corrupted copies; every second copy sinks by `float_m` instead of
    floating."""
    seed: int = 0

    def __post_init__(self):
        if not (self.piece_s > 0 and 0 < self.min_piece_s <= self.piece_s):
            raise ValueError(f"piece_s must be > 0 and min_piece_s in (0, piece_s], got {self.piece_s} and "
                             f"{self.min_piece_s}")
        if self.corrupted_copies < 0:
            raise ValueError(f"corrupted_copies must be >= 0, got {self.corrupted_copies}")


def motion_files(paths: list[str | os.PathLike]) -> list[Path]:
    """The motion files named or held (not recursively) by the directories named, sorted per directory."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.suffix.lower() in MOTION_SUFFIXES and f.is_file())
            if not found:
                raise InputError(p, f"no motion files ({', '.join(MOTION_SUFFIXES)}) in this directory")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise InputError(p, "no such file or directory")
    return out


def single_characters(clip: Clip) -> list[Clip]:
    """Each character of `clip` as a clip of its own, props left out (a prior tracks one character)."""
    return [Clip(clip.fps, [m.copy()], clip.name if len(clip.characters) == 1 else f"{clip.name}_{m.name}",
                 clip.source, [], dict(clip.meta), clip.asset, clip.start_time_code) for m in clip.characters]


def pieces(clip: Clip, piece_s: float, min_piece_s: float) -> list[Clip]:
    """`clip` cut into consecutive pieces of about `piece_s` (the last one joined to the one before when shorter
    than `min_piece_s`); a clip shorter than `piece_s` is one piece."""
    size = max(int(round(piece_s * clip.fps)), 2)
    bounds = list(range(0, clip.frames, size)) + [clip.frames]
    if len(bounds) > 2 and bounds[-1] - bounds[-2] < min_piece_s * clip.fps:
        del bounds[-2]
    out = []
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        piece = clip.cut(a, b)
        piece.name = clip.name if len(bounds) == 2 else f"{clip.name}_{k}"
        out.append(piece)
    return out


def training_clips(paths: list[str | os.PathLike], cfg: TrainingSetCfg = TrainingSetCfg(),
                   device: str | None = None) -> list[Clip]:
    """Every clip of the training set (see the module), named after its file, piece, mirror and copy."""
    from ..edit.corrupt import CorruptConfig, corrupt_clip
    from ..edit.loop import loop_clip
    from ..edit.mirror import mirror_clip
    from ..io.importers import import_motion

    files = motion_files(paths)
    rng = np.random.default_rng(cfg.seed)
    out: list[Clip] = []
    for path in files:
        for clip in single_characters(import_motion(path, name=path.stem)):  # named after its file
            clip = loop_clip(clip, cfg.piece_s)  # a looping cycle (a DeepMimic walk's 1.3 s) tiled to a piece
            if clip.duration < MIN_CLIP_S:
                raise InputError(path, f"{clip.duration:.2f} s: too short to track (at least {MIN_CLIP_S:g} s)")
            for piece in pieces(clip, cfg.piece_s, cfg.min_piece_s):
                sides = [piece, mirror_clip(piece)] if cfg.mirror else [piece]
                for side in sides:
                    out.append(side)
                    for k in range(cfg.corrupted_copies):
                        artifacts = dict(cfg.artifacts)
                        if k % 2 == 1 and "float_m" in artifacts:
                            artifacts["sink_m"] = artifacts.pop("float_m")
                        bad = corrupt_clip(side, CorruptConfig(**artifacts, seed=int(rng.integers(1 << 31)),
                                                               device=device))
                        bad.name = f"{side.name}_corrupt{k}"
                        out.append(bad)
    return out
