"""The before/after report of a cleanup: `warpclean report RAW.usda REFINED.usda -o DIR`.

DIR gets (every file written atomically; existing ones refused unless force, all checked before any work):
- report.json: {"raw": <ArtifactReport JSON>, "refined": <ArtifactReport JSON>,
                "differences": {metric: {"raw", "refined", "change", "change_pct"}}, "files": [names]}
  change = refined - raw in the metric's unit; change_pct = 100 * change / |raw| (null where raw is 0 or a figure
  does not apply).
- root_height.png, penetration.png, feet.png (`warpclean.review.plots`), filmstrip.png and preview.gif
  (`warpclean.review.render`), and report.html: one self-contained page with all of them embedded and the table.
Clips with several characters are compared character by character; inter-character penetration is in the table.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from ..analysis.report import SUMMARY_KEYS
from ..atomic import check_output_path, write_text_atomic
from ..clip import Clip
from ..errors import InputError

REPORT_FILES = ("report.json", "report.html", "root_height.png", "penetration.png", "feet.png", "filmstrip.png",
                "preview.gif")

# metric -> (label, unit, how the value is shown: factor and format)
METRIC_LABELS = {
    "self_penetration_max_m": ("self-penetration max", "cm", 100.0, ".2f"),
    "self_penetration_mean_m": ("self-penetration mean", "cm", 100.0, ".3f"),
    "self_penetration_frames": ("frames with ρ_t > 1 cm", "frames", 1.0, ".0f"),
    "inter_penetration_max_m": ("inter-character penetration max", "cm", 100.0, ".2f"),
    "ground_penetration_mm": ("ground penetration", "mm", 1.0, ".2f"),
    "floating_mm": ("floating", "mm", 1.0, ".2f"),
    "floating_unsupported_mm": ("floating, held up (no flight)", "mm", 1.0, ".2f"),
    "foot_skate_m_s": ("foot skate (mean stance speed)", "m/s", 1.0, ".3f"),
    "foot_skate_ratio": ("stance frames sliding", "%", 100.0, ".1f"),
    "foot_chatter_frames": ("foot chatter (planted foot hopping)", "frames", 1.0, ".0f"),
    "jitter_m_s2": ("jitter", "m/s²", 1.0, ".2f"),
    "pop_frames": ("popping frames (capture glitches)", "frames", 1.0, ".0f"),
    "root_height_min_m": ("root height min", "m", 1.0, ".3f"),
    "root_height_max_m": ("root height max", "m", 1.0, ".3f"),
}


@dataclass
class Report:
    """What `write_report` wrote: the folder, the files (name -> path), both analyses and their differences."""

    out_dir: Path
    files: dict[str, Path]
    raw: object  # ArtifactReport
    refined: object  # ArtifactReport
    differences: dict


def differences(raw_summary: dict, refined_summary: dict) -> dict:
    """Per summary metric: raw, refined, change (refined - raw) and change in % of |raw| (None where undefined)."""
    out = {}
    for key in SUMMARY_KEYS:
        a, b = raw_summary.get(key), refined_summary.get(key)
        change = None if a is None or b is None else round(float(b) - float(a), 9)
        pct = None if change is None or abs(a) < 1e-12 else round(100.0 * change / abs(a), 3)
        out[key] = {"raw": a, "refined": b, "change": change, "change_pct": pct}
    return out


def table_rows(diffs: dict) -> list[tuple[str, str, str, str, str]]:
    """(metric, unit, raw, refined, change %) as display strings, in SUMMARY_KEYS order."""
    rows = []
    for key in SUMMARY_KEYS:
        label, unit, k, spec = METRIC_LABELS[key]
        d = diffs[key]
        fmt = lambda v: "n/a" if v is None else format(v * k, spec)  # noqa: E731
        pct = "n/a" if d["change_pct"] is None else f"{d['change_pct']:+.1f}%"
        if d["change_pct"] is None and d["change"] is not None:
            pct = "±0" if abs(d["change"]) < 1e-12 else "new"
        rows.append((label, unit, fmt(d["raw"]), fmt(d["refined"]), pct))
    return rows


def props_table(rows: list[dict]) -> tuple[str, str, list[str], list[list[str]]]:
    """The report's props section: the refined prop against the raw one (`analysis.props.compare_props`)."""
    cm = lambda v: "n/a" if v is None else f"{v * 100:.1f}"  # noqa: E731
    body = [[r["name"], cm(r["mean_m"]), cm(r["max_m"]), cm(r["landing_error_m"]),
             "n/a" if r["reference_launch_frame"] is None else str(r["reference_launch_frame"]),
             "none" if r["foot_contact_offset_frames"] is None else f"{r['foot_contact_offset_frames']:+d}"]
            for r in rows]
    return ("Props: refined against raw", "props",
            ["prop", "trajectory mean cm", "trajectory max cm", "landing point cm", "raw launch frame",
             "foot contact, frames from launch"], body)


def check_report_dir(out_dir: str | os.PathLike, force: bool = False) -> Path:
    """The report folder (created later if missing); InputError for a file in the way or outputs that exist."""
    d = Path(out_dir)
    if d.exists() and not d.is_dir():
        raise InputError(d, "report path exists and is not a folder")
    if not d.parent.exists():
        raise InputError(d, f"folder {d.parent} does not exist")
    if d.is_dir():
        for name in REPORT_FILES:
            check_output_path(d / name, force)
    return d


def write_report(raw: Clip, refined: Clip, out_dir: str | os.PathLike, force: bool = False,
                 device: str | None = None, reports=None, pictures: bool = True) -> Report:
    """Analyse both clips (unless `reports` gives the two ArtifactReports) and write the report into out_dir.

    pictures: False leaves out filmstrip.png and preview.gif (the slow part: about 0.1 s per drawn panel).
    """
    from .plots import write_compare_plots
    from .render import render_animation, render_filmstrip
    from .stage import check_pair, worst_penetration_frames

    d = check_report_dir(out_dir, force)
    check_pair(raw, refined)
    if reports is None:
        from ..analysis.artifacts import analyze

        reports = (analyze(raw, device), analyze(refined, device))
    rep_raw, rep_ref = reports
    d.mkdir(exist_ok=True)
    files: dict[str, Path] = {}
    for p in write_compare_plots(rep_raw, rep_ref, d):
        files[p.name] = p
    if pictures:
        rows = [("raw", raw, "raw"), ("refined", refined, "refined")]
        # the filmstrip shows the raw clip's worst penetration frame among evenly spaced ones
        from .render import RenderConfig, filmstrip_frames

        frames = filmstrip_frames(raw.frames, RenderConfig().filmstrip_frames)
        worst = [f for c in range(len(raw.characters)) for f in worst_penetration_frames(rep_raw, c, 1)[0]]
        if worst and worst[0] not in frames:
            frames = sorted(set(frames[:-2] + [worst[0], frames[-1]]))
        files["filmstrip.png"] = render_filmstrip(rows, d / "filmstrip.png", frames=frames, force=True,
                                                  device=device)
        files["preview.gif"] = render_animation(rows, d / "preview.gif", force=True, device=device)
    j_raw, j_ref = rep_raw.to_json(), rep_ref.to_json()
    diffs = differences(j_raw["summary"], j_ref["summary"])
    names = ["report.json", "report.html", *files]
    props = []
    if raw.props:
        from ..analysis.props import compare_props

        props = compare_props(rep_ref.props, rep_raw.props, refined.props, raw.props)
    payload = {"raw_clip": raw.name, "refined_clip": refined.name, "raw_source": raw.source,
               "refined_source": refined.source, "raw": j_raw, "refined": j_ref, "differences": diffs,
               "props": props, "files": names}
    write_text_atomic(d / "report.json", json.dumps(payload, indent=1) + "\n")
    files["report.json"] = d / "report.json"

    from .html import report_html

    images = [(caption, files[name]) for name, caption in (
        ("filmstrip.png", "Filmstrip: raw (pink) above refined (teal)"),
        ("preview.gif", "Animated preview"),
        ("penetration.png", "Penetration depth ρ_t, peaks marked"),
        ("root_height.png", "Root height and lowest point"),
        ("feet.png", "Feet: height and horizontal speed, contact frames shaded"),
    ) if name in files]
    info = [("raw", f"{raw.name} ({raw.source or 'in memory'})"),
            ("refined", f"{refined.name} ({refined.source or 'in memory'})"),
            ("frames", f"{raw.frames} at {raw.fps:g} fps ({raw.frames / raw.fps:.2f} s)"),
            ("characters", ", ".join(m.name for m in raw.characters))]
    html = report_html(f"warpclean report: {raw.name} vs {refined.name}", info, table_rows(diffs), images,
                       tables=[props_table(props)] if props else [])
    write_text_atomic(d / "report.html", html)
    files["report.html"] = d / "report.html"
    return Report(d, files, rep_raw, rep_ref, diffs)


def report_files(raw_path, refined_path, out_dir, force: bool = False, device: str | None = None,
                 pictures: bool = True) -> Report:
    """Load both USD clips and write the report (what `warpclean report` does); outputs checked first."""
    from ..io.usd_clip import load_clip

    check_report_dir(out_dir, force)
    return write_report(load_clip(raw_path), load_clip(refined_path), out_dir, force=force, device=device,
                        pictures=pictures)
