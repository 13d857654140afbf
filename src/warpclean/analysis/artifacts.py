"""Artifact analysis of a clip on device: penetration, ground contact, foot sliding, jitter.

`analyze(clip)` runs forward kinematics and the kernels of `warpclean.kernels.{penetration, ground, feet, jitter}`
over all frames and characters at once, and only brings the per-frame results back to the host; stance detection
and the summary (PhysDiff's ground penetration and floating, skate speed and ratio) are NumPy on those arrays.

The shapes and the pairs tested for penetration: `sim.shapes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..character import Character
from ..clip import Clip
from ..kernels import feet as feet_k
from ..kernels import ground as ground_k
from ..kernels import jitter as jitter_k
from ..kinematics import body_transforms_wp
from ..sim.shapes import DeviceShapes, build_pairs, build_shape_table, penetration_per_frame, shape_segments
from .pops import pop_deviation, pop_half_window, pop_threshold
from .report import ArtifactReport, ArtifactSummary


@dataclass(frozen=True)
class AnalysisConfig:
    """Thresholds of the analysis (the issue's and PhysDiff's figures)."""

    stance_height_m: float = 0.025
    """A foot is in contact while its lowest point is below this height, m."""
    stance_min_s: float = 0.15
    """Shortest run of contact frames that counts as a stance, s."""
    stance_trim: float = 0.2
    """Fraction of each stance left out at either end (heel strike, toe off) when measuring skate."""
    skate_speed_m_s: float = 0.2
    """Horizontal foot speed above which a stance frame counts as sliding, m/s."""
    ground_tolerance_m: float = 0.005
    """PhysDiff's contact tolerance for ground penetration and floating, m."""
    penetrating_frame_m: float = 0.01
    """Self-penetration depth above which a frame counts as penetrating, m."""
    rest_overlap_m: float = 0.0
    """A self pair whose rest-pose depth exceeds this is excluded, m."""
    pop_threshold_m: float = 0.25
    """A frame pops when some body is further than this from the median of its positions around it, m
    (`analysis.pops`): beyond what a fast hand's turn at 60 fps reaches, well inside a lost track's jump."""
    pop_accel_m_s2: float = 150.0
    """...or than smooth motion at this acceleration strays from that median over the window, where that is more
    (`pops.pop_threshold`: 33 cm at 30 fps). The shared clips' fastest limbs (the run, the backflip) come to 65%."""
    pop_window_s: float = 0.05
    """Half width of that median window, s (at least 2 frames): the longest glitch it sees through."""
    chatter_stance_min_s: float = 0.2
    """Stances at least this long are where foot chatter is looked for (`foot_chatter`), s."""
    chatter_edge_s: float = 0.1
    """...away from their first and last this much (heel strike, toe-off), s."""
    chatter_step_m: float = 0.02
    """A planted foot chatters where its origin moves more than this within `chatter_window_s`, m."""
    chatter_window_s: float = 1.0 / 30.0
    """The time a chatter step is measured over: one frame at 30 fps, four at 120 fps (so one threshold holds at
    every frame rate), s."""
    chatter_gap_max_s: float = 0.1
    """A foot that leaves contact for at most this long between two such stances chatters over the gap, s."""
    penetration_launch: str = "auto"
    """"fused" (frame x group, loop over pairs), "pairs" (frame x pair, then reduce), or "auto" (see _launch_mode)."""


def _launch_mode(config: AnalysisConfig, device) -> str:
    if config.penetration_launch != "auto":
        return config.penetration_launch
    # CPU kernels run on one thread: the fused loop saves writing and re-reading [T, P] depths (measured in
    # benchmarks/bench_analysis.py). On a GPU, one thread per (frame, pair) has far more parallelism.
    return "fused" if wp.get_device(device).is_cpu else "pairs"


def stance_runs(lowest_z: np.ndarray, fps: float, height_m: float, min_s: float) -> list[tuple[int, int]]:
    """Runs [start, end) of frames with lowest_z < height_m lasting at least min_s seconds."""
    below = np.concatenate([[False], lowest_z < height_m, [False]])
    edges = np.flatnonzero(np.diff(below.astype(np.int8)))
    min_frames = int(np.ceil(min_s * fps - 1e-9))
    return [(int(s), int(e)) for s, e in zip(edges[::2], edges[1::2]) if e - s >= min_frames]


def inner_runs(runs: list[tuple[int, int]], trim: float) -> list[tuple[int, int]]:
    """Each run [start, end) with `trim` of its length left out at either end; runs that leave nothing are dropped."""
    out = []
    for s, e in runs:
        k = int(round(trim * (e - s)))
        if e - k > s + k:
            out.append((s + k, e - k))
    return out


def inner_frames(runs: list[tuple[int, int]], frames: int, trim: float) -> np.ndarray:
    """Mask [T] of each run's inner frames, `trim` of its length left out at either end."""
    mask = np.zeros(frames, bool)
    for s, e in inner_runs(runs, trim):
        mask[s:e] = True
    return mask


def foot_chatter(lowest_z: np.ndarray, step_m: np.ndarray, fps: float, config: AnalysisConfig = AnalysisConfig()
                 ) -> np.ndarray:
    """[T] bool: frames where one planted foot is disturbed inside its stance, from its lowest point [T] (m) and its
    origin's displacement over the chatter window [T] (m, `kernels.feet.foot_step_displacement`).

    Counted: inside a stance of at least `chatter_stance_min_s`, away from its first and last `chatter_edge_s`, a
    step longer than `chatter_step_m`; and the frames of a lift of at most `chatter_gap_max_s` between two such
    stances (a shuffle: the foot hops after a drifting body). Heel strike, toe-off and swings are not chatter."""
    t = lowest_z.shape[0]
    out = np.zeros(t, bool)
    runs = stance_runs(lowest_z, fps, config.stance_height_m, config.chatter_stance_min_s)
    edge = int(round(config.chatter_edge_s * fps))
    for s, e in runs:
        inner = slice(s + edge, max(e - edge, s + edge))
        out[inner] |= step_m[inner] > config.chatter_step_m
    gap_max = int(np.floor(config.chatter_gap_max_s * fps + 1e-9))
    for (_, e0), (s1, _) in zip(runs, runs[1:]):
        if s1 - e0 <= gap_max:
            out[e0:s1] = True
    return out


def chatter_lag(fps: float, config: AnalysisConfig = AnalysisConfig()) -> int:
    """Frames the chatter step is measured over at `fps`: `chatter_window_s`, at least one."""
    return max(1, int(round(config.chatter_window_s * fps)))


def device_poses(clip: Clip, device) -> tuple[wp.array, wp.array]:
    """Body positions and rotations of every character, flattened [sum_c T * B_c] (character-major)."""
    total = sum(m.frames * m.character.body_count for m in clip.characters)
    pos = wp.empty(total, dtype=wp.vec3, device=device)
    rot = wp.empty(total, dtype=wp.quat, device=device)
    base = 0
    for m in clip.characters:
        p, q = body_transforms_wp(m, device)
        n = m.frames * m.character.body_count
        wp.copy(pos, p.flatten(), dest_offset=base, count=n)
        wp.copy(rot, q.flatten(), dest_offset=base, count=n)
        base += n
    return pos, rot


def analyze(clip: Clip, device: str | None = None, config: AnalysisConfig = AnalysisConfig()) -> ArtifactReport:
    """Measure the artifacts of `clip` (validated first) on `device` (Warp's default when None)."""
    clip.validate()
    device = wp.get_device(device)
    t, fps = clip.frames, float(clip.fps)
    chars = [(m.name, m.character) for m in clip.characters]
    n_chars = len(chars)
    shapes = build_shape_table(chars)
    pairs = build_pairs(chars, config.rest_overlap_m, device)
    dev = DeviceShapes(shapes, [ch.body_count for _, ch in chars], t, device)
    pos, rot = device_poses(clip, device)

    # penetration
    seg0, seg1 = shape_segments(dev, pos, rot, t, device)
    max_depth, worst = penetration_per_frame(seg0, seg1, dev.radius, pairs, t, _launch_mode(config, device), device)

    # ground
    lowest = wp.empty((t, n_chars), dtype=float, device=device)
    wp.launch(ground_k.lowest_points, dim=(t, n_chars),
              inputs=[pos, rot, dev.layout, dev.struct],
              outputs=[lowest], device=device)

    # feet
    foot_names, foot_char, foot_body, f_start, f_end = [], [], [], [], []
    for c, (cname, ch) in enumerate(chars):
        for name in ch.foot_bodies:
            b = ch.body_index(name)
            s0, s1 = shapes.body_shape_range(c, b)
            foot_names.append((cname, name))
            foot_char.append(c)
            foot_body.append(b)
            f_start.append(s0)
            f_end.append(s1)
    n_feet = len(foot_names)
    foot_low = np.zeros((t, n_feet))
    foot_speed = np.zeros((t, n_feet))
    foot_step = np.zeros((t, n_feet))
    if n_feet:
        i32 = lambda x: wp.array(np.asarray(x, np.int32), dtype=wp.int32, device=device)  # noqa: E731
        low_w = wp.empty((t, n_feet), dtype=float, device=device)
        speed_w = wp.empty((t, n_feet), dtype=float, device=device)
        wp.launch(feet_k.foot_metrics, dim=(t, n_feet),
                  inputs=[pos, rot, dev.layout, i32(foot_char), i32(foot_body), i32(f_start), i32(f_end), dev.struct,
                          t, fps],
                  outputs=[low_w, speed_w], device=device)
        foot_low, foot_speed = low_w.numpy().astype(np.float64), speed_w.numpy().astype(np.float64)
        step_w = wp.empty((t, n_feet), dtype=float, device=device)
        wp.launch(feet_k.foot_step_displacement, dim=(t, n_feet),
                  inputs=[pos, dev.layout, i32(foot_char), i32(foot_body), chatter_lag(fps, config)],
                  outputs=[step_w], device=device)
        foot_step = step_w.numpy().astype(np.float64)

    # jitter
    jitter = np.zeros((max(t - 2, 0), n_chars))
    if t >= 3:
        jit_w = wp.empty((t - 2, n_chars), dtype=float, device=device)
        wp.launch(jitter_k.body_jitter, dim=(t - 2, n_chars), inputs=[pos, dev.layout, fps],
                  outputs=[jit_w], device=device)
        jitter = jit_w.numpy().astype(np.float64)

    # host side: stances and the summary
    stance = np.zeros((t, n_feet), bool)
    skate_frames = np.zeros((t, n_feet), bool)
    chatter = np.zeros((t, n_feet), bool)
    for f in range(n_feet):
        chatter[:, f] = foot_chatter(foot_low[:, f], foot_step[:, f], fps, config)
        runs = stance_runs(foot_low[:, f], fps, config.stance_height_m, config.stance_min_s)
        for s, e in runs:
            stance[s:e, f] = True
        skate_frames[:, f] = inner_frames(runs, t, config.stance_trim)

    root_height = np.stack([m.root_pos_w[:, 2] for m in clip.characters], axis=1).astype(np.float64)
    lowest_h = lowest.numpy().astype(np.float64)
    pos_host = pos.numpy()
    unsupported = held_up_height(pos_host, rot.numpy(), clip, lowest_h, config.ground_tolerance_m)
    half_window = pop_half_window(fps, config.pop_window_s)
    pops = pop_deviations(pos_host, clip, half_window)
    pop_thr = pop_threshold(fps, half_window, config.pop_threshold_m, config.pop_accel_m_s2)
    self_pen = max_depth[:, :n_chars]
    inter_pen = max_depth[:, n_chars] if n_chars > 1 else None
    inter_worst = worst[:, n_chars] if n_chars > 1 else None
    report = ArtifactReport(
        clip=clip.name, fps=fps, frames=t, characters=[c for c, _ in chars], excluded_pairs=pairs.excluded,
        pair_names=pairs.names, self_penetration_m=self_pen, self_worst_pair=worst[:, :n_chars],
        inter_penetration_m=inter_pen, inter_worst_pair=inter_worst, lowest_point_m=lowest_h,
        unsupported_height_m=unsupported, root_height_m=root_height, foot_names=foot_names, foot_lowest_m=foot_low,
        foot_speed_m_s=foot_speed, foot_stance=stance, foot_skate_frames=skate_frames, foot_chatter=chatter,
        jitter_m_s2=jitter,
        summary=ArtifactSummary(), skate_speed_m_s=config.skate_speed_m_s, pop_deviation_m=pops,
        pop_threshold_m=pop_thr)
    report.summary = summarize(report, config)
    if clip.props:
        from .props import analyze_props

        report.props = analyze_props(clip, pos, rot, dev, shapes.names, device)
    return report


def pose_self_penetration(character: Character, body_pos: np.ndarray, body_rot: np.ndarray, device=None,
                          config: AnalysisConfig = AnalysisConfig()) -> np.ndarray:
    """Self-penetration depth [K] of K poses of one character given as world body origins [K, B, 3] and
    orientations [K, B, 4] (a simulated state, not a clip), with the pairs `analyze` tests."""
    device = wp.get_device(device)
    k = int(body_pos.shape[0])
    chars = [("c", character)]
    shapes = build_shape_table(chars)
    pairs = build_pairs(chars, config.rest_overlap_m, device)
    dev = DeviceShapes(shapes, [character.body_count], k, device)
    pos = wp.array(np.asarray(body_pos, np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)
    rot = wp.array(np.asarray(body_rot, np.float32).reshape(-1, 4), dtype=wp.quat, device=device)
    seg0, seg1 = shape_segments(dev, pos, rot, k, device)
    depth, _ = penetration_per_frame(seg0, seg1, dev.radius, pairs, k, _launch_mode(config, device), device)
    return depth[:, 0]


def per_character(flat: np.ndarray, clip: Clip):
    """(index, motion, [T, B, ...] block) per character of an array flattened as `device_poses` lays poses out
    (character by character, [T*B] each)."""
    base = 0
    for c, m in enumerate(clip.characters):
        n, b = m.frames * m.character.body_count, m.character.body_count
        yield c, m, flat[base:base + n].reshape(m.frames, b, *flat.shape[1:])
        base += n


def pop_deviations(pos: np.ndarray, clip: Clip, half_window: int) -> np.ndarray:
    """[T, C] `pops.pop_deviation` of each character from the flattened body positions."""
    out = np.zeros((clip.frames, len(clip.characters)))
    for c, _, p in per_character(pos, clip):
        out[:, c] = pop_deviation(p, half_window)
    return out


def held_up_height(pos: np.ndarray, rot: np.ndarray, clip: Clip, lowest: np.ndarray, tolerance_m: float) -> np.ndarray:
    """[T, C] `support.unsupported_height` of each character from the flattened poses and the lowest points [T, C]."""
    from .support import centre_of_mass, unsupported_height

    out = np.zeros_like(lowest)
    for (c, m, p), (_, _, r) in zip(per_character(pos, clip), per_character(rot, clip)):
        com = centre_of_mass(p, r, m.character)
        out[:, c] = unsupported_height(lowest[:, c], com[:, 2], float(clip.fps), tolerance_m)
    return out


def summarize(report: ArtifactReport, config: AnalysisConfig = AnalysisConfig()) -> ArtifactSummary:
    """The clip-level figures from the per-frame arrays (pooled over characters and feet)."""
    rho = report.self_penetration_m
    h = report.lowest_point_m
    tol = config.ground_tolerance_m
    speeds = report.foot_speed_m_s[report.foot_skate_frames]
    return ArtifactSummary(
        self_penetration_max_m=float(rho.max()),
        self_penetration_mean_m=float(rho.mean()),
        self_penetration_frames=int((rho.max(axis=1) > config.penetrating_frame_m).sum()),
        inter_penetration_max_m=None if report.inter_penetration_m is None else float(report.inter_penetration_m.max()),
        ground_penetration_mm=float(np.maximum(0.0, -(h + tol)).mean() * 1000.0),
        floating_mm=float(np.maximum(0.0, h - tol).mean() * 1000.0),
        floating_unsupported_mm=float(report.unsupported_height_m.mean() * 1000.0),
        foot_skate_m_s=float(speeds.mean()) if speeds.size else None,
        foot_skate_ratio=float((speeds > config.skate_speed_m_s).mean()) if speeds.size else None,
        foot_chatter_frames=int(report.foot_chatter.any(axis=1).sum()) if report.foot_chatter.size else 0,
        jitter_m_s2=float(report.jitter_m_s2.mean()) if report.jitter_m_s2.size else None,
        pop_frames=int(report.pop_flags().any(axis=1).sum()),
        root_height_min_m=float(report.root_height_m.min()),
        root_height_max_m=float(report.root_height_m.max()),
    )


def analyze_file(clip_path, json_path=None, plots_dir=None, device: str | None = None, force: bool = False,
                 config: AnalysisConfig = AnalysisConfig(), against=None) -> ArtifactReport:
    """Load a USD clip, analyze it, and write the JSON report and plots if asked (what `warpclean analyze` does).

    against: a reference clip (the raw input of a cleanup) whose props the clip's props are compared with.

    Outputs are checked before anything is computed, and written only once the analysis has succeeded.
    """
    from ..atomic import check_output_path
    from ..errors import InputError
    from ..io.usd_clip import load_clip
    from . import plots

    if json_path is not None:
        check_output_path(json_path, force)
    if plots_dir is not None:
        from pathlib import Path

        d = Path(plots_dir)
        if d.exists() and not d.is_dir():
            raise InputError(d, "plots path exists and is not a folder")
        if not d.parent.exists():
            raise InputError(d, f"folder {d.parent} does not exist")
        if d.is_dir():
            for name in plots.PLOT_FILES:
                check_output_path(d / name, force)
    try:
        wp_device = wp.get_device(device)
    except Exception as err:  # warp raises RuntimeError/ValueError for unknown or absent devices
        raise InputError(None, f"device {device!r} is not available ({err})") from None
    clip = load_clip(clip_path)
    reference = load_clip(against) if against is not None else None
    report = analyze(clip, wp_device, config)
    if reference is not None:
        from .props import compare_props

        if reference.fps != clip.fps:
            raise InputError(against, f"{reference.fps:g} fps, the clip {clip_path} has {clip.fps:g}")
        report.props_vs_reference = compare_props(report.props, analyze(reference, wp_device, config).props,
                                                  clip.props, reference.props)
    if json_path is not None:
        report.write_json(json_path, force)
    if plots_dir is not None:
        plots.write_plots(report, plots_dir, force)
    return report
