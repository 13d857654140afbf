"""Pictures of a motion, drawn headless on the CPU with matplotlib's Agg backend: filmstrips (PNG) and animated
previews (GIF through Pillow, MP4 through ffmpeg: on PATH or from the optional `imageio-ffmpeg` package).

The view is orthographic, from a fixed direction (a three-quarter view from the front right, slightly above), and
follows the characters' pelvises. Each collision shape is drawn as its exact orthographic outline (sphere: a circle,
capsule: a stadium, box: the hull of its corners), far shapes first; the ground is a grid on z = 0 with a soft
shadow under each foot that darkens as the foot nears the ground and turns into a contact mark (outlined) when the
foot's lowest point is within the analysis' stance height.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import quat
from ..atomic import atomic_path, check_output_path
from ..clip import Clip
from ..errors import InputError
from ..kinematics import body_transforms
from .colors import role_color
from .geometry import motion_shapes_w

RENDER_SUFFIXES = (".png", ".gif", ".mp4")
CONTACT_HEIGHT_M = 0.025  # the analysis' stance height: a foot this low is in contact
SHADOW_FADE_M = 0.3  # a shadow fades out when its foot is this high


@dataclass(frozen=True)
class RenderConfig:
    """How pictures are drawn."""

    azimuth_deg: float = -55.0
    """View direction: where the viewer stands, from +X (the characters' forward) towards -Y (their right), deg."""
    elevation_deg: float = 12.0
    """How far above the horizon the viewer looks down from, deg."""
    view_m: float = 2.4
    """Height of the visible region, m (the width follows the panel's aspect)."""
    panel_px: int = 240
    """Panel height in pixels."""
    filmstrip_frames: int = 6
    """Frames in a filmstrip (evenly spaced, first and last included)."""
    preview_fps: float = 10.0
    """Highest frame rate of an animated preview (the clip is subsampled to it)."""
    preview_max_frames: int = 150
    """Most frames in an animated preview (longer clips are subsampled further)."""


@dataclass
class _Track:
    """Everything drawn for one character of one clip, every frame."""

    frames: list  # ShapeFrame per shape
    pos: np.ndarray  # [T, S, 3]
    rot: np.ndarray  # [T, S, 4]
    pelvis: np.ndarray  # [T, 3]
    feet: np.ndarray  # [T, F, 3]: lowest foot point (x, y of the foot, z of its lowest corner)
    color: tuple


def _roles_for(clip: Clip, role: str | None) -> list[str]:
    """Colour role per character: given, or from a review stage's names (<char>_raw / <char>_refined)."""
    if role is not None:
        return [role] * len(clip.characters)
    return ["raw" if m.name.endswith("_raw") else "refined" if m.name.endswith("_refined") else "clip"
            for m in clip.characters]


def _tracks(clip: Clip, role: str | None, offset=(0.0, 0.0, 0.0), device=None) -> list[_Track]:
    out = []
    roles = _roles_for(clip, role)
    counters: dict[str, int] = {}
    for m, r in zip(clip.characters, roles):
        index = counters.get(r, 0)
        counters[r] = index + 1
        pose = body_transforms(m, device)
        frames, pos, rot = motion_shapes_w(m, body_pose=pose)
        pos = pos + np.asarray(offset)
        feet = []
        for name in m.character.foot_bodies:
            b = m.character.body_index(name)
            corners = [_corners(pos[:, s], rot[:, s], f.shape.half_extents) if f.shape.kind == "box"
                       else (pos[:, s] - np.array([0, 0, f.shape.radius]))[:, None]
                       for s, f in enumerate(frames) if f.body == b]
            pts = np.concatenate(corners, axis=1)  # [T, K, 3]
            low = pts[..., 2].min(axis=1)
            feet.append(np.concatenate([pose[0][:, b, :2] + np.asarray(offset)[:2], low[:, None]], axis=1))
        out.append(_Track(frames, pos, rot, pose[0][:, 0] + np.asarray(offset),
                          np.stack(feet, axis=1) if feet else np.zeros((m.frames, 0, 3)), role_color(r, index)))
    return out


def _corners(pos: np.ndarray, rot: np.ndarray, half) -> np.ndarray:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    local = signs * np.asarray(half, float)  # [8, 3]
    t = pos.shape[0]
    return pos[:, None] + quat.rotate(np.broadcast_to(rot[:, None], (t, 8, 4)), np.broadcast_to(local, (t, 8, 3)))


class _View:
    """Orthographic projection: screen x (right), screen y (up) and depth (away from the viewer)."""

    def __init__(self, cfg: RenderConfig):
        az, el = np.radians(cfg.azimuth_deg), np.radians(cfg.elevation_deg)
        eye_dir = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])  # towards the viewer
        self.forward = -eye_dir
        self.right = np.cross(self.forward, [0.0, 0.0, 1.0])
        self.right /= np.linalg.norm(self.right)
        self.up = np.cross(self.right, self.forward)

    def xy(self, p: np.ndarray) -> np.ndarray:
        return np.stack([p @ self.right, p @ self.up], axis=-1)

    def depth(self, p: np.ndarray) -> np.ndarray:
        return p @ self.forward


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2D points (monotone chain), counter-clockwise."""
    pts = sorted(map(tuple, np.round(points, 12)))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        h = []
        for p in seq:
            while len(h) >= 2 and cross(h[-2], h[-1], p) <= 0:
                h.pop()
            h.append(p)
        return h

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _stadium(a: np.ndarray, b: np.ndarray, r: float, n: int = 12) -> np.ndarray:
    """Outline of the 2D stadium around segment a-b with radius r (a circle when a == b)."""
    d = b - a
    length = np.linalg.norm(d)
    base = np.arctan2(d[1], d[0]) if length > 1e-9 else 0.0
    if length <= 1e-9:
        ang = np.linspace(0, 2 * np.pi, 2 * n, endpoint=False)
        return a + r * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    ang_b = base + np.linspace(-np.pi / 2, np.pi / 2, n)
    ang_a = base + np.linspace(np.pi / 2, 3 * np.pi / 2, n)
    return np.concatenate([b + r * np.stack([np.cos(ang_b), np.sin(ang_b)], 1),
                           a + r * np.stack([np.cos(ang_a), np.sin(ang_a)], 1)])


def _shape_outline(view: _View, sf, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    s = sf.shape
    if s.kind == "sphere":
        c = view.xy(pos)
        return _stadium(c, c, s.radius)
    if s.kind == "capsule":
        h = quat.rotate(rot, np.array([0.0, 0.0, 0.5 * sf.capsule_height]))
        return _stadium(view.xy(pos - h), view.xy(pos + h), s.radius)
    return _hull(view.xy(_corners(pos[None], rot[None], s.half_extents)[0]))


def _darker(color, k=0.6):
    return tuple(k * c for c in color)


def draw_frame(ax, tracks: list[_Track], f: int, view: _View, cfg: RenderConfig, center: np.ndarray,
               aspect: float = 1.0) -> None:
    """Draw frame f of `tracks` on `ax` (cleared), centred on the world point `center`."""
    from matplotlib.patches import Polygon

    ax.cla()
    ax.set_axis_off()
    c2 = view.xy(center)
    half_h = 0.5 * cfg.view_m
    half_w = half_h * aspect
    ax.set_xlim(c2[0] - half_w, c2[0] + half_w)
    ax.set_ylim(c2[1] - 0.35 * half_h - half_h * 0.65, c2[1] + half_h * 1.35 - 0.35 * half_h)
    ax.set_aspect("equal")
    # ground: a grid on z = 0 around the centre, drawn under everything
    g = 0.5
    span = np.arange(np.floor((center[0] - 6) / g) * g, center[0] + 6 + g, g)
    spany = np.arange(np.floor((center[1] - 6) / g) * g, center[1] + 6 + g, g)
    ax.add_patch(Polygon(view.xy(np.array([[span[0], spany[0], 0], [span[-1], spany[0], 0],
                                           [span[-1], spany[-1], 0], [span[0], spany[-1], 0]])),
                         closed=True, facecolor="0.93", edgecolor="none", zorder=0))
    for x in span:
        ax.plot(*view.xy(np.array([[x, spany[0], 0], [x, spany[-1], 0]])).T, color="0.82", lw=0.5, zorder=0.1)
    for y in spany:
        ax.plot(*view.xy(np.array([[span[0], y, 0], [span[-1], y, 0]])).T, color="0.82", lw=0.5, zorder=0.1)
    # shadows and contact marks
    ring = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    for tr in tracks:
        for foot in tr.feet[f]:
            h = max(foot[2], 0.0)
            alpha = 0.45 * max(0.0, 1.0 - h / SHADOW_FADE_M)
            r = 0.09 + 0.1 * min(h, SHADOW_FADE_M)
            pts = np.stack([foot[0] + r * 1.3 * np.cos(ring), foot[1] + r * np.sin(ring), np.zeros_like(ring)], 1)
            contact = foot[2] < CONTACT_HEIGHT_M
            ax.add_patch(Polygon(view.xy(pts), closed=True, facecolor=(0, 0, 0, alpha),
                                 edgecolor=_darker(tr.color, 0.7) if contact else "none", lw=1.2, zorder=0.2))
    # shapes, far first (painter's algorithm)
    items = []
    for tr in tracks:
        for s, sf in enumerate(tr.frames):
            items.append((float(view.depth(tr.pos[f, s])), tr, s, sf))
    items.sort(key=lambda it: -it[0])
    for z, (_, tr, s, sf) in enumerate(items):
        outline = _shape_outline(view, sf, tr.pos[f, s], tr.rot[f, s])
        ax.add_patch(Polygon(outline, closed=True, facecolor=tr.color, edgecolor=_darker(tr.color), lw=0.6,
                             zorder=1 + z * 1e-3))


def _centers(tracks: list[_Track]) -> np.ndarray:
    """Per frame, the point a panel follows: the mean pelvis, at half the pelvis height."""
    c = np.mean([t.pelvis for t in tracks], axis=0)
    return np.stack([c[:, 0], c[:, 1], 0.5 * c[:, 2] + 0.35], axis=1)


def filmstrip_frames(frames: int, count: int) -> list[int]:
    return sorted(set(int(round(x)) for x in np.linspace(0, frames - 1, min(count, frames))))


def render_filmstrip(rows: list[tuple[str, Clip, str | None]], path, frames: list[int] | None = None,
                     cfg: RenderConfig = RenderConfig(), force: bool = False, device=None) -> Path:
    """A PNG grid: one row per (label, clip, colour role), one column per frame. Roles: "raw", "refined", "clip"
    or None (from the character names)."""
    path = check_output_path(path, force)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fps = rows[0][1].fps
    n = rows[0][1].frames
    frames = frames if frames is not None else filmstrip_frames(n, cfg.filmstrip_frames)
    view = _View(cfg)
    tracks = [_tracks(clip, role, device=device) for _, clip, role in rows]
    centers = _centers([t for row in tracks for t in row])
    inch = cfg.panel_px / 100.0
    fig, axes = plt.subplots(len(rows), len(frames), figsize=(inch * 0.8 * len(frames), inch * len(rows)),
                             squeeze=False, dpi=100)
    fig.subplots_adjust(left=0.04, right=0.995, top=0.9, bottom=0.01, wspace=0.02, hspace=0.04)
    for r, (label, _, _) in enumerate(rows):
        for c, f in enumerate(frames):
            ax = axes[r, c]
            draw_frame(ax, tracks[r], f, view, cfg, centers[f], aspect=0.8)
            if r == 0:
                ax.set_title(f"frame {f}  ({f / fps:.2f} s)", fontsize=8)
        axes[r, 0].text(-0.02, 0.5, label, transform=axes[r, 0].transAxes, rotation=90, ha="right", va="center",
                        fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def _ffmpeg() -> str | None:
    exe = shutil.which("ffmpeg")
    if exe:
        return exe
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    return imageio_ffmpeg.get_ffmpeg_exe()


def render_animation(panels: list[tuple[str, Clip, str | None]], path, cfg: RenderConfig = RenderConfig(),
                     force: bool = False, device=None) -> Path:
    """An animated preview (.gif or .mp4), one panel per (label, clip, role) side by side, every panel following
    the same point so that raw and refined stay comparable."""
    path = check_output_path(path, force)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise InputError(path, "an animated preview must end in .gif or .mp4")
    ffmpeg = _ffmpeg() if suffix == ".mp4" else None
    if suffix == ".mp4" and ffmpeg is None:
        raise InputError(path, "writing .mp4 needs ffmpeg (on PATH, or `pip install imageio-ffmpeg`); "
                               "write a .gif instead")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, PillowWriter

    clip0 = panels[0][1]
    step = max(1, int(np.ceil(clip0.fps / cfg.preview_fps)))
    frames = list(range(0, clip0.frames, step))
    if len(frames) > cfg.preview_max_frames:
        step = int(np.ceil(clip0.frames / cfg.preview_max_frames))
        frames = list(range(0, clip0.frames, step))
    out_fps = clip0.fps / step
    view = _View(cfg)
    tracks = [_tracks(clip, role, device=device) for _, clip, role in panels]
    centers = _centers([t for row in tracks for t in row])
    inch = cfg.panel_px / 100.0
    fig, axes = plt.subplots(1, len(panels), figsize=(inch * len(panels), inch), squeeze=False, dpi=100)
    fig.subplots_adjust(left=0.0, right=1.0, top=0.92, bottom=0.0, wspace=0.0)
    if suffix == ".gif":
        writer = PillowWriter(fps=out_fps)
    else:
        matplotlib.rcParams["animation.ffmpeg_path"] = ffmpeg
        # even pixel sizes for yuv420p
        w, h = fig.get_size_inches() * fig.dpi
        fig.set_size_inches((int(w) // 2 * 2) / fig.dpi, (int(h) // 2 * 2) / fig.dpi)
        writer = FFMpegWriter(fps=out_fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    with atomic_path(path) as tmp:
        with writer.saving(fig, str(tmp), dpi=fig.dpi):
            for f in frames:
                for p, (label, _, _) in enumerate(panels):
                    draw_frame(axes[0, p], tracks[p], f, view, cfg, centers[f], aspect=1.0)
                    axes[0, p].set_title(f"{label}  {f / clip0.fps:.2f} s", fontsize=8)
                writer.grab_frame()
    plt.close(fig)
    return path


def render_clip(clip: Clip, path, cfg: RenderConfig = RenderConfig(), force: bool = False, device=None) -> Path:
    """`warpclean render`: a filmstrip (.png) or an animated preview (.gif/.mp4) of one clip on its own."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in RENDER_SUFFIXES:
        raise InputError(path, f"output must end in one of {', '.join(RENDER_SUFFIXES)}")
    check_output_path(path, force)
    panels = [(clip.name, clip, None)]
    if suffix == ".png":
        return render_filmstrip(panels, path, cfg=cfg, force=force, device=device)
    return render_animation(panels, path, cfg=cfg, force=force, device=device)


def render_file(clip_path: str | os.PathLike, out: str | os.PathLike, force: bool = False, frames: int | None = None,
                device=None) -> Path:
    """Load a USD clip (or a review stage) and render it (what `warpclean render` does)."""
    from ..io.usd_clip import load_clip

    path = Path(out)
    if path.suffix.lower() not in RENDER_SUFFIXES:
        raise InputError(path, f"output must end in one of {', '.join(RENDER_SUFFIXES)}")
    check_output_path(path, force)
    cfg = RenderConfig() if frames is None else RenderConfig(filmstrip_frames=frames)
    if frames is not None and frames < 1:
        raise InputError(None, "--frames must be at least 1")
    return render_clip(load_clip(clip_path), path, cfg=cfg, force=force, device=device)
