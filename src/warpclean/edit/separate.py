"""Characters of one clip moved apart where the capture put them through each other (a kinematic pre-pass).

Video capture places each person from a monocular depth guess, so two people who passed close get bodies 10 cm and
more inside each other: the error is mostly *where* a whole character is, not how it moves. Relaxed termination lets
the physics part them, but a policy must then learn to yield (wait, step aside) while keeping its balance through
the collision, which a short training does not (the duo demo's walkers fall where they meet). This pass removes the
gross part of that overlap before training by moving whole characters sideways: per frame a horizontal offset per
character, smooth in time, as small as gets every pair of characters within `tolerance_m` of touching. The
physics then cleans what is left (the contacts, the relaxation), and the feet the offset slides.

How: the inter-character capsule depths (the analysis' kernels, `kernels.penetration`) are evaluated with the
characters shifted; per frame each overlapping character is pushed down the gradient of its summed depth (central
differences, one launch for all frames and shifts) by half its worst depth above the tolerance (both characters of a
pair move), the pushes are smoothed with a Gaussian in time and added to the offsets, until no frame is above the
tolerance. Only horizontal offsets: characters stand on one ground.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..analysis.artifacts import AnalysisConfig, device_poses
from ..sim.shapes import DeviceShapes, build_pairs, build_shape_table, shape_segments
from ..clip import Clip
from ..kernels import penetration as pen_k


@dataclass
class SeparationCfg:
    """The pre-pass that moves characters apart (`separate_characters`); off unless enabled."""

    enabled: bool = False
    """Apply it before training (`[separation] enabled = true` in `warpclean clean --config`). Off by default: the
    method's own answer to inter-character penetration is the relaxed termination; this is for captures whose
    characters are gross distances inside each other (the whole torso), which the relaxation alone leaves to the
    policy to undo."""
    tolerance_m: float = 0.01
    """Depth between two characters left to the physics (its relaxation is kappa times this), m. 1 cm: the duo
    demo parted to 0.0 cm was played whole; at 3 cm its walkers keep a contact to get through, for
    offsets only 1% smaller (24.2 against 24.5 cm)."""
    smooth_s: float = 0.5
    """Standard deviation of the Gaussian that spreads each push over time, s: the duo demo's walkers (torsos 10.6
    cm inside each other) then part by 24 cm each over about two seconds, at most 0.29 m/s sideways, a change of
    path rather than a slide (0.25 s: 0.46 m/s)."""
    max_iterations: int = 60
    """Rounds of push-and-smooth; each moves the overlapping frames by half their excess depth (spread)."""
    probe_m: float = 0.01
    """Shift of the central differences that give each push's direction, m."""


@dataclass
class SeparationReport:
    offsets_m: np.ndarray  # [T, M, 2] horizontal offset added to each character's root, m
    depth_before_m: np.ndarray  # [T] worst inter-character depth of the input, m
    depth_after_m: np.ndarray  # [T] the same after the offsets, m
    iterations: int

    def to_json(self) -> dict:
        moved = np.linalg.norm(self.offsets_m, axis=-1)  # [T, M]
        return {"iterations": self.iterations,
                "inter_depth_before_max_m": float(self.depth_before_m.max(initial=0.0)),
                "inter_depth_after_max_m": float(self.depth_after_m.max(initial=0.0)),
                "offset_max_m": [float(v) for v in moved.max(axis=0, initial=0.0)],
                "frames_moved_1cm": int((moved > 0.01).any(axis=1).sum())}


def gaussian_smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """x [T, ...] convolved along axis 0 with a normalised Gaussian (edges held: the first and last frames repeat)."""
    if sigma_frames <= 0:
        return x.copy()
    half = int(np.ceil(3.0 * sigma_frames))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_frames) ** 2)
    k /= k.sum()
    padded = np.concatenate([np.repeat(x[:1], half, 0), x, np.repeat(x[-1:], half, 0)], 0)
    out = np.zeros_like(x, dtype=np.float64)
    for i, w in enumerate(k):
        out += w * padded[i:i + x.shape[0]]
    return out


class _InterDepths:
    """Inter-character capsule depths of a clip's frames with its characters shifted horizontally."""

    def __init__(self, clip: Clip, device):
        chars = [(m.name, m.character) for m in clip.characters]
        shapes = build_shape_table(chars)
        pairs = build_pairs(chars, AnalysisConfig().rest_overlap_m, device)
        inter = slice(int(pairs.group_start[-2]), int(pairs.group_start[-1]))
        self.device = device
        self.frames = clip.frames
        self.chars = len(chars)
        self.shape_char = shapes.char.astype(np.int64)
        self.pair_a, self.pair_b = pairs.a[inter], pairs.b[inter]
        self.pair_ca, self.pair_cb = self.shape_char[self.pair_a], self.shape_char[self.pair_b]
        dev = DeviceShapes(shapes, [ch.body_count for _, ch in chars], clip.frames, device)
        pos, rot = device_poses(clip, device)
        seg0, seg1 = shape_segments(dev, pos, rot, clip.frames, device)
        self.seg0, self.seg1 = seg0.numpy().astype(np.float64), seg1.numpy().astype(np.float64)  # [T, S, 3]
        self.radius = dev.radius
        self.pa = wp.array(self.pair_a, dtype=wp.int32, device=device)
        self.pb = wp.array(self.pair_b, dtype=wp.int32, device=device)

    def pair_depths(self, offsets: np.ndarray) -> np.ndarray:
        """Depth [K, T, P] of every inter pair with offsets [K, T, M, 2] (K shifted copies in one launch)."""
        k = offsets.shape[0]
        shift = np.zeros((k, self.frames, self.seg0.shape[1], 3))
        shift[..., :2] = offsets[:, :, self.shape_char]
        rows = k * self.frames
        s0 = wp.array((self.seg0[None] + shift).reshape(rows, -1, 3).astype(np.float32), dtype=wp.vec3,
                      device=self.device)
        s1 = wp.array((self.seg1[None] + shift).reshape(rows, -1, 3).astype(np.float32), dtype=wp.vec3,
                      device=self.device)
        depth = wp.zeros((rows, self.pair_a.size), dtype=float, device=self.device)
        wp.launch(pen_k.pair_depths, dim=depth.shape, inputs=[s0, s1, self.radius, self.pa, self.pb],
                  outputs=[depth], device=self.device)
        return depth.numpy().astype(np.float64).reshape(k, self.frames, -1)

    def per_character(self, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """From pair depths [..., P]: each character's worst [..., M] inter depth and the sum of its squares [..., M]
        (whose gradient leans towards the deepest pairs, where a plain sum lets many shallow ones outvote them)."""
        worst = np.zeros(depth.shape[:-1] + (self.chars,))
        total = np.zeros_like(worst)
        for c in range(self.chars):
            mine = (self.pair_ca == c) | (self.pair_cb == c)
            if mine.any():
                worst[..., c] = depth[..., mine].max(axis=-1)
                total[..., c] = np.square(depth[..., mine]).sum(axis=-1)
        return worst, total


def separation_offsets(clip: Clip, cfg: SeparationCfg = SeparationCfg(), device=None) -> SeparationReport:
    """The smooth horizontal root offsets [T, M, 2] that bring every pair of `clip`'s characters within
    `cfg.tolerance_m` of touching (see the module's docstring)."""
    t, m = clip.frames, len(clip.characters)
    offsets = np.zeros((t, m, 2))
    if m < 2:
        zero = np.zeros(t)
        return SeparationReport(offsets, zero, zero, 0)
    depths = _InterDepths(clip, device)
    h = cfg.probe_m
    # probes: each character shifted by +-h along x and along y, the others still
    probe = np.zeros((4 * m, t, m, 2))
    for c in range(m):
        for j, (axis, sign) in enumerate(((0, 1), (0, -1), (1, 1), (1, -1))):
            probe[4 * c + j, :, c, axis] = sign * h
    sigma = cfg.smooth_s * clip.fps
    before = None
    it = 0
    gain = np.ones((t, m))  # grows on frames whose excess the last round did not cut (neighbours' pushes cancel)
    last_excess = None
    for it in range(cfg.max_iterations + 1):
        worst, _ = depths.per_character(depths.pair_depths(offsets[None])[0])  # [T, M]
        if before is None:
            before = worst.max(axis=1)
        excess = np.maximum(worst - cfg.tolerance_m, 0.0)
        if it == cfg.max_iterations or not excess.any():
            break
        _, total = depths.per_character(depths.pair_depths(offsets[None] + probe))  # [4M, T, M]
        grad = np.zeros((t, m, 2))
        for c in range(m):
            grad[:, c, 0] = (total[4 * c, :, c] - total[4 * c + 1, :, c]) / (2 * h)
            grad[:, c, 1] = (total[4 * c + 2, :, c] - total[4 * c + 3, :, c]) / (2 * h)
        norm = np.linalg.norm(grad, axis=-1, keepdims=True)
        direction = -grad / np.maximum(norm, 1e-9)
        direction[norm[..., 0] < 1e-6] = 0.0  # no direction at this shift (a flat sum): the next round may have one
        if last_excess is not None:
            stuck = (excess > 0) & (excess > 0.9 * last_excess)
            gain = np.where(stuck, np.minimum(gain * 1.5, 20.0), 1.0)
        last_excess = excess
        push = direction * (0.5 * gain * excess)[..., None]
        spread = gaussian_smooth(push, sigma)
        # the spread lowers a short overlap's peak push: scale it back where it is lower than the frame's own
        peak = np.linalg.norm(push, axis=-1).max()
        got = np.linalg.norm(spread, axis=-1).max()
        offsets += spread * (peak / got if got > 0 else 0.0)
    after = worst.max(axis=1)
    return SeparationReport(offsets, before, after, it)


def apply_offsets(clip: Clip, offsets: np.ndarray) -> Clip:
    """A copy of `clip` with offsets [T, M, 2] added to each character's root x and y (its props stay)."""
    out = clip.copy()
    for c, motion in enumerate(out.characters):
        motion.root_pos_w = motion.root_pos_w.copy()
        motion.root_pos_w[:, :2] += offsets[:, c]
    return out


def separate_characters(clip: Clip, cfg: SeparationCfg = SeparationCfg(),
                        device=None) -> tuple[Clip, SeparationReport]:
    """`clip` with its characters moved apart (a copy; the input is untouched) and what was done."""
    report = separation_offsets(clip, cfg, device)
    if not np.any(report.offsets_m):
        return clip, report
    out = apply_offsets(clip, report.offsets_m)
    out.meta = dict(out.meta, separated=report.to_json())
    return out, report
