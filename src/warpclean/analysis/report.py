"""The result of `analyze`: per-frame arrays, the clip summary, the JSON layout and the terminal table.

JSON (`ArtifactReport.to_json`), the issue's layout; per-character entries are keyed by character name:
{"clip", "fps", "frames", "characters": [names],
 "excluded_pairs": [{"pair": [char, body, char, body], "shapes": [shape, shape], "reason": "adjacent"|"rest_overlap"}],
 "summary": {"self_penetration_max_m", "self_penetration_mean_m", "self_penetration_frames", "inter_penetration_max_m",
             "ground_penetration_mm", "floating_mm", "floating_unsupported_mm", "foot_skate_m_s", "foot_skate_ratio",
             "foot_chatter_frames", "jitter_m_s2", "pop_frames", "root_height_min_m", "root_height_max_m"},
 "per_frame": {"self_penetration_m": {char: [T]}, "inter_penetration_m": [T] | null,
               "worst_pair": {"self": {char: [[char, body, char, body] | null] * T}, "inter": [...] * T | null},
               "lowest_point_m": {char: [T]}, "unsupported_height_m": {char: [T]}, "root_height_m": {char: [T]},
               "foot_stance": {char: {foot body: [bool] * T}}, "foot_speed_m_s": {char: {foot body: [T]}},
               "foot_chatter": {char: {foot body: [bool] * T}},
               "pop_deviation_m": {char: [T]}},
 "props": [one entry per prop, see `warpclean.analysis.props.analyze_props`; [] when the clip has none],
 "props_vs_reference": [with `analyze --against`: `warpclean.analysis.props.compare_props` rows]}
Summary figures pool characters (and feet); null where a figure does not apply (inter penetration of a single
character, skate without any stance, jitter of fewer than 3 frames).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np

from .pops import frames_text

SUMMARY_KEYS = ("self_penetration_max_m", "self_penetration_mean_m", "self_penetration_frames",
                "inter_penetration_max_m", "ground_penetration_mm", "floating_mm", "floating_unsupported_mm",
                "foot_skate_m_s", "foot_skate_ratio", "foot_chatter_frames", "jitter_m_s2", "pop_frames",
                "root_height_min_m", "root_height_max_m")
PER_FRAME_KEYS = ("self_penetration_m", "inter_penetration_m", "worst_pair", "lowest_point_m", "unsupported_height_m",
                  "root_height_m", "foot_stance", "foot_speed_m_s", "foot_chatter", "pop_deviation_m")


@dataclass
class ArtifactSummary:
    """Clip-level figures. Depths and heights in m, ground figures in mm, speeds in m/s, jitter in m/s^2."""

    self_penetration_max_m: float = 0.0
    self_penetration_mean_m: float = 0.0
    self_penetration_frames: int = 0  # frames where some character's rho_t > 1 cm
    inter_penetration_max_m: float | None = None
    ground_penetration_mm: float = 0.0  # PhysDiff: mean_t max(0, -(h_t + 5 mm))
    floating_mm: float = 0.0  # PhysDiff: mean_t max(0, h_t - 5 mm); a jump's flight counts
    floating_unsupported_mm: float = 0.0  # mean_t of the same height on frames nothing holds up (`support`): no flight
    foot_skate_m_s: float | None = None  # mean horizontal foot speed over the inner 60% of stances
    foot_skate_ratio: float | None = None  # fraction of those frames faster than 0.2 m/s
    foot_chatter_frames: int = 0  # frames where some planted foot is disturbed inside its stance (`foot_chatter`)
    jitter_m_s2: float | None = None
    pop_frames: int = 0  # frames where some body jumps off its neighbours (`analysis.pops`): capture glitches
    root_height_min_m: float = 0.0
    root_height_max_m: float = 0.0


@dataclass
class ArtifactReport:
    """Per-frame results of `analyze`; T frames, C characters, F feet (all characters' feet, in order)."""

    clip: str
    fps: float
    frames: int
    characters: list[str]
    excluded_pairs: list[dict]
    pair_names: list[list[str]]  # [character, body, character, body] per tested pair
    self_penetration_m: np.ndarray  # [T, C] rho_t per character
    self_worst_pair: np.ndarray  # [T, C] index into pair_names, -1 where rho_t = 0
    inter_penetration_m: np.ndarray | None  # [T], None for one character
    inter_worst_pair: np.ndarray | None  # [T]
    lowest_point_m: np.ndarray  # [T, C] lowest collision point h_t
    unsupported_height_m: np.ndarray  # [T, C] h_t - 5 mm where the centre of mass does not fall at g, else 0
    root_height_m: np.ndarray  # [T, C] pelvis origin height
    foot_names: list[tuple[str, str]]  # (character, foot body) per foot
    foot_lowest_m: np.ndarray  # [T, F]
    foot_speed_m_s: np.ndarray  # [T, F] horizontal speed of the foot body
    foot_stance: np.ndarray  # [T, F] bool: in a stance
    foot_skate_frames: np.ndarray  # [T, F] bool: inner frames of a stance, where skate is measured
    foot_chatter: np.ndarray  # [T, F] bool: a planted foot disturbed inside its stance (`artifacts.foot_chatter`)
    jitter_m_s2: np.ndarray  # [T - 2, C]
    summary: ArtifactSummary
    skate_speed_m_s: float = 0.2  # threshold for "sliding" frames, for plots
    pop_deviation_m: np.ndarray | None = None  # [T, C] furthest body from its windowed median (`analysis.pops`)
    pop_threshold_m: float = 0.25  # a frame pops above this deviation
    props: list[dict] = field(default_factory=list)  # `analysis.props.analyze_props` entries
    props_vs_reference: list[dict] | None = None  # `analysis.props.compare_props` rows (analyze --against)

    def pair_name(self, index: int) -> list[str] | None:
        return None if index < 0 else list(self.pair_names[index])

    def sliding(self) -> np.ndarray:
        """[T, F] bool: measured stance frames faster than the skate threshold."""
        return self.foot_skate_frames & (self.foot_speed_m_s > self.skate_speed_m_s)

    def stance_by_foot(self) -> dict[tuple[str, str], np.ndarray]:
        """(character, foot body) -> [T] bool stance of that foot (`keys.displaced_stance_feet` takes this)."""
        return {name: self.foot_stance[:, f] for f, name in enumerate(self.foot_names)}

    def pop_flags(self) -> np.ndarray:
        """[T, C] bool: the frames of each character that pop (capture glitches)."""
        if self.pop_deviation_m is None:
            return np.zeros((self.frames, len(self.characters)), bool)
        return self.pop_deviation_m > self.pop_threshold_m

    def to_json(self) -> dict:
        r6 = lambda a: [round(float(x), 6) for x in a]  # noqa: E731
        names = self.characters
        feet: dict[str, dict[str, int]] = {c: {} for c in names}
        for f, (c, body) in enumerate(self.foot_names):
            feet[c][body] = f
        summary = {k: _plain(v) for k, v in asdict(self.summary).items()}
        inter = self.inter_penetration_m
        per_frame = {
            "self_penetration_m": {c: r6(self.self_penetration_m[:, i]) for i, c in enumerate(names)},
            "inter_penetration_m": None if inter is None else r6(inter),
            "worst_pair": {
                "self": {c: [self.pair_name(int(p)) for p in self.self_worst_pair[:, i]] for i, c in enumerate(names)},
                "inter": None if self.inter_worst_pair is None else [self.pair_name(int(p))
                                                                     for p in self.inter_worst_pair],
            },
            "lowest_point_m": {c: r6(self.lowest_point_m[:, i]) for i, c in enumerate(names)},
            "unsupported_height_m": {c: r6(self.unsupported_height_m[:, i]) for i, c in enumerate(names)},
            "root_height_m": {c: r6(self.root_height_m[:, i]) for i, c in enumerate(names)},
            "foot_stance": {c: {b: [bool(x) for x in self.foot_stance[:, f]] for b, f in feet[c].items()}
                            for c in names},
            "foot_speed_m_s": {c: {b: r6(self.foot_speed_m_s[:, f]) for b, f in feet[c].items()} for c in names},
            "foot_chatter": {c: {b: [bool(x) for x in self.foot_chatter[:, f]] for b, f in feet[c].items()}
                             for c in names},
            "pop_deviation_m": {c: r6(np.zeros(self.frames) if self.pop_deviation_m is None
                                      else self.pop_deviation_m[:, i]) for i, c in enumerate(names)},
        }
        return {"clip": self.clip, "fps": float(self.fps), "frames": int(self.frames), "characters": list(names),
                "excluded_pairs": [dict(e) for e in self.excluded_pairs], "summary": summary,
                "per_frame": per_frame, "props": [dict(p) for p in self.props],
                **({} if self.props_vs_reference is None else {"props_vs_reference": self.props_vs_reference})}

    def write_json(self, path, force: bool = False) -> None:
        """Write `to_json()` atomically; refuses an existing file unless force."""
        from ..atomic import check_output_path, write_text_atomic

        write_text_atomic(check_output_path(path, force), json.dumps(self.to_json(), indent=1) + "\n")

    def table(self) -> str:
        """The summary as a two-column text table, with the worst self and inter pairs."""
        s = self.summary
        fmt = lambda v, spec: "n/a" if v is None else format(v, spec)  # noqa: E731
        reasons = [e["reason"] for e in self.excluded_pairs]
        rows = [
            ("frames", f"{self.frames} at {self.fps:g} fps ({self.frames / self.fps:.2f} s)"),
            ("characters", ", ".join(self.characters)),
            ("self-penetration max", f"{fmt(s.self_penetration_max_m * 100, '.2f')} cm"
                                     + self._worst_text(self.self_penetration_m, self.self_worst_pair)),
            ("self-penetration mean", f"{s.self_penetration_mean_m * 100:.2f} cm"),
            ("frames with rho > 1 cm", f"{s.self_penetration_frames} of {self.frames}"),
            ("inter-penetration max", "n/a (one character)" if s.inter_penetration_max_m is None else
             f"{s.inter_penetration_max_m * 100:.2f} cm"
             + self._worst_text(self.inter_penetration_m[:, None], self.inter_worst_pair[:, None])),
            ("ground penetration", f"{s.ground_penetration_mm:.1f} mm"),
            ("floating", f"{s.floating_mm:.1f} mm"),
            ("floating, held up (no flight)", f"{s.floating_unsupported_mm:.1f} mm"),
            ("foot skate", "n/a (no stance)" if s.foot_skate_m_s is None else
             f"{s.foot_skate_m_s:.3f} m/s, {s.foot_skate_ratio * 100:.0f}% of stance frames > "
             f"{self.skate_speed_m_s:g} m/s"),
            ("foot chatter", f"{s.foot_chatter_frames} frames (a planted foot hopping or stepping > 2 cm)"),
            ("jitter", f"{fmt(s.jitter_m_s2, '.2f')} m/s^2"),
            ("pops (capture glitches)", self._pops_text()),
            ("root height", f"{s.root_height_min_m:.3f} .. {s.root_height_max_m:.3f} m"),
            ("excluded pairs", f"{reasons.count('adjacent')} adjacent, {reasons.count('rest_overlap')} overlapping "
                               f"at rest"),
        ]
        for p in self.props:
            d = p["foot_distance_at_launch_m"]
            launch = "no launch" if p["launch_frame"] is None else f"launch at frame {p['launch_frame']}" + (
                "" if d is None else f", nearest foot {d * 100:.1f} cm away")
            rows.append((f"prop {p['name']}", f"{len(p['contact_frames'])} contact frames, {launch}"))
        if self.props_vs_reference:
            from .props import comparison_text

            rows += [(f"prop {r['name']} vs reference", comparison_text(r)) for r in self.props_vs_reference]
        width = max(len(k) for k, _ in rows)
        return "\n".join([f"artifacts of {self.clip}"] + [f"  {k.ljust(width)}  {v}" for k, v in rows])

    def _pops_text(self) -> str:
        frames = np.flatnonzero(self.pop_flags().any(axis=1))
        if not frames.size:
            return f"none (no body > {self.pop_threshold_m * 100:.0f} cm off its neighbours)"
        return f"{frames.size} frames ({frames_text(frames)}), up to {self.pop_deviation_m.max() * 100:.0f} cm off"

    def _worst_text(self, depth: np.ndarray, worst: np.ndarray) -> str:
        if depth.size == 0 or depth.max() <= 0.0:
            return ""
        t, c = np.unravel_index(int(np.argmax(depth)), depth.shape)
        name = self.pair_name(int(worst[t, c]))
        return f" at frame {t} ({'/'.join(name[:2])} vs {'/'.join(name[2:])})" if name else ""


def _plain(v):
    if v is None:
        return None
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    return round(float(v), 6)
