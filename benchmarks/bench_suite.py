"""Benchmark suite: the cleanup on many clips at once, every figure relative to the clean clip.

A fixed suite of runs (`SUITE`): shared DeepMimic clips and CMU takes from a production rig, each put through
`warpclean corrupt` with fixed seeds (so every run sees the same input), most with compound video-capture artifacts
(arms 5 cm into the body, the root drifting at 0.3 m/s, floating or sunk 3.5 cm, joint jitter), three with the root
drift alone. Each run cleans its input with the main job's defaults (`warpclean.train.clean`, the config's 4096
worlds on a GPU) for the mode's training budget, alone on the card, and writes one row:

- held whole in the final rollout, and the training time of the first whole play (`clean`'s evaluations);
- self-penetration max, ground penetration, held-up floating of the clean clip, the input and the refined clip;
- skate excess removed = (skate_input - skate_refined) / (skate_input - skate_clean), where the input skates more
  than the clean clip, with the refined and clean skate beside it: each clip's skate on its own stances
  (`warpclean analyze`'s, what an animator sees), the input's on the clean clip's stances where it has none of its own
  (a floating input); the three on the clean clip's stances are kept beside them;
- foot chatter frames (`warpclean analyze`'s `summary.foot_chatter_frames`) of all three;
- jitter of the refined clip and of the input over the clean clip's;
- root-relative and global MPJPE of the refined clip and of the input to the clean clip;
- the issue's targets checked per row, and over the rows (median / worst clip) in the table's head.

Rows accumulate in `--out/suite_<mode>.json` (`suite_<mode>_<config stem>.json` with `--config`, `..._seed<N>` with a
training `--seed` other than 0, so rows of one config or seed never replace another's; a run replaces its own row),
each with its code commit (the last commit that touched the code, `-dirty` when the tree differs from it there), its input's definition, card and date; the
Markdown table beside it marks rows of another code commit or definition stale and leaves them out of the summary.

    PYTHONPATH=src python benchmarks/bench_suite.py [--mode full|screen] [--runs walk_all,...] [--skip-done]
        [--max-minutes M | --max-iterations K] [--num-envs N] [--device cuda:0|cpu] [--config FILE.toml] [--out DIR]
    full: every run, 5 training minutes each (what defaults change on); screen: a subset at 2 minutes, for trying
        ideas. --render rewrites the Markdown from the JSON (after fetching rows from a GPU machine).
    CPU end to end: --runs walk_drift --max-iterations 2 --num-envs 2 --device cpu --out /tmp/suite
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))

SHARED = ROOT.parent / "shared" / "data" / "motions"
# ../shared beside the checkout, or these where it is elsewhere (a GPU machine gets carried copies)
DEEPMIMIC = Path(os.environ.get("WARPCLEAN_DEEPMIMIC_DIR", SHARED / "deepmimic"))
CMU_CC = Path(os.environ.get("WARPCLEAN_CMU_CC_DIR", SHARED / "cmu-cc"))
CODE_PATHS = ("src", "kernels", "assets", "scripts", "pyproject.toml")  # what a row's figures depend on, with its
# run's definition (`SuiteRun.definition`): a change to either makes the row stale

ARM, DRIFT, FLOAT, SINK, JITTER = 0.05, 0.3, 0.035, 0.035, 0.02
POSE_ARTIFACTS = ("arm_penetration_m", "jitter_rad", "slide_m_s", "pop_m")  # the ones that change the pose itself


def compound(float_or_sink: str, jitter: bool = True) -> dict:
    """The compound artifacts of a video capture: arms into the body, root drift, float or sink, jitter."""
    out = {"arm_penetration_m": ARM, "root_drift_m_s": DRIFT, float_or_sink: FLOAT if float_or_sink == "float_m"
           else SINK}
    if jitter:
        out["jitter_rad"] = JITTER
    return out


@dataclass(frozen=True)
class SuiteRun:
    name: str
    source: str  # "deepmimic:<name>" (humanoid3d_<name>.txt) or "cmu-cc:<take>" (<take>.bvh)
    artifacts: dict = field(hash=False)  # CorruptConfig keywords
    seed: int
    screen: bool = False  # in the screening subset

    def definition(self) -> dict:
        """What the run's input is made of: a row made from another definition is stale."""
        return {"source": self.source, "artifacts": dict(self.artifacts), "seed": self.seed,
                "clip_seconds": CLIP_SECONDS}


SUITE = (
    SuiteRun("walk_all", "deepmimic:walk", compound("float_m"), 11, screen=True),
    SuiteRun("jog_all", "deepmimic:jog", compound("sink_m"), 12),
    SuiteRun("run_all", "deepmimic:run", compound("float_m"), 13),
    SuiteRun("jump_all", "deepmimic:jump", compound("sink_m"), 14, screen=True),
    SuiteRun("kick_all", "deepmimic:kick", compound("float_m"), 15),
    SuiteRun("punch_all", "deepmimic:punch", compound("sink_m"), 16),
    SuiteRun("dance_all", "deepmimic:dance_a", compound("float_m"), 17, screen=True),
    SuiteRun("getup_all", "deepmimic:getup_faceup", compound("sink_m", jitter=False), 18, screen=True),
    SuiteRun("cartwheel_all", "deepmimic:cartwheel", compound("float_m"), 19),
    SuiteRun("cc_walk_all", "cmu-cc:005_01", compound("sink_m"), 20),
    SuiteRun("cc_dance_all", "cmu-cc:005_11", compound("float_m", jitter=False), 21),
    SuiteRun("cc_dribble_all", "cmu-cc:006_02", compound("sink_m"), 22),
    SuiteRun("walk_drift", "deepmimic:walk", {"root_drift_m_s": DRIFT}, 23, screen=True),
    SuiteRun("jog_drift", "deepmimic:jog", {"root_drift_m_s": DRIFT}, 24),
    SuiteRun("cc_walk_drift", "cmu-cc:005_01", {"root_drift_m_s": DRIFT}, 25),
)
MODES = {"full": 5.0, "screen": 2.0}  # training minutes per run
CLIP_SECONDS = 4.0  # looping clips tiled to at least this, CMU takes cut to it (the kick and punch are shorter)
SKATE_MARGIN_M_S = 0.01  # the input must skate this much more than the clean clip for "excess removed" to apply

# the issue's targets: (median, worst) over the suite's rows where both are given, else every row
TARGETS = {
    "held_whole": "every clip held whole",
    "skate_excess_removed": "skate excess removed >= 80% median, >= 60% worst",
    "foot_chatter": "foot chatter no higher than the clean clip's",
    "jitter_ratio": "jitter <= 1.1x median, <= 1.3x worst the clean clip's; <= the input's without added jitter",
    "mpjpe_rr": "root-relative MPJPE <= 4 cm median, <= 6 cm worst; <= the input's without a pose artifact",
    "self_penetration": "self-penetration <= 1 cm",
    "ground_penetration": "ground penetration <= 5 mm",
    "held_up_floating": "held-up floating <= 5 mm",
}


def suite_runs(mode: str, names: str | None = None) -> list[SuiteRun]:
    """The runs of a mode (the screening subset or all), or the named ones in suite order."""
    if names:
        wanted = [n.strip() for n in names.split(",") if n.strip()]
        known = {r.name: r for r in SUITE}
        if missing := [n for n in wanted if n not in known]:
            raise SystemExit(f"bench_suite: no such run: {', '.join(missing)} (runs: {', '.join(known)})")
        return [r for r in SUITE if r.name in wanted]
    return [r for r in SUITE if mode == "full" or r.screen]


def load_clean_clip(source: str, seconds: float = CLIP_SECONDS):
    """The clean clip of a suite source: a DeepMimic clip (looping ones tiled to `seconds`) or a CMU take cut to
    its first `seconds`."""
    kind, name = source.split(":", 1)
    if kind == "deepmimic":
        from warpclean.io.deepmimic import load_deepmimic
        from warpclean.edit.loop import loop_clip

        return loop_clip(load_deepmimic(DEEPMIMIC / f"humanoid3d_{name}.txt"), seconds)
    if kind == "cmu-cc":
        from warpclean.io.importers import import_motion

        from warpclean.io.bvh import read_bvh

        path = CMU_CC / f"{name}.bvh"
        take = read_bvh(path)  # its length and frame time, so that the retarget runs on the cut alone
        return import_motion(path, end=min(take.frames, int(round(seconds / take.frame_time)) + 1))
    raise ValueError(f"unknown suite source {source!r}")


# ------------------------------------------------------------------------------------------- the row's figures


def _ratio(a, b):
    return None if a is None or b is None or b <= 0 else a / b


def body_errors_cm(clip, clean_clip, device: str = "cpu") -> dict:
    """{body: root-relative error to the clean clip (cm)} of the clip's first character (the suite's clips have one)."""
    from warpclean.analysis.mpjpe import per_body_mpjpe

    errors = next(iter(per_body_mpjpe(clip, clean_clip, device).values()))
    return {body: round(100.0 * e, 2) for body, e in errors.items()}


def suite_input(run: SuiteRun, device: str = "cpu"):
    """(clean clip, the run's input: the clean clip through `warpclean corrupt` with the run's artifacts and seed)."""
    from warpclean.edit.corrupt import CorruptConfig, corrupt_clip

    clean = load_clean_clip(run.source)
    return clean, corrupt_clip(clean, CorruptConfig(**run.artifacts, seed=run.seed, device=device))


def relative_figures(clean: dict, given: dict, refined: dict, mpjpe_input: dict, mpjpe_refined: dict,
                     skates: tuple | None = None) -> dict:
    """The suite's figures of one run from the three analysis summaries (`ArtifactSummary` as dicts), the two
    MPJPE dicts (`warpclean.analysis.mpjpe.clip_mpjpe` against the clean clip) and the three skate speeds (clean,
    input, refined; the summaries' own where not given)."""
    sk_c, sk_i, sk_r = skates or (clean["foot_skate_m_s"], given["foot_skate_m_s"], refined["foot_skate_m_s"])
    excess = None
    if None not in (sk_c, sk_i, sk_r) and sk_i - sk_c > SKATE_MARGIN_M_S:
        excess = (sk_i - sk_r) / (sk_i - sk_c)
    return {
        "self_penetration_max_cm": [round(s["self_penetration_max_m"] * 100, 3) for s in (clean, given, refined)],
        "ground_penetration_mm": [round(s["ground_penetration_mm"], 3) for s in (clean, given, refined)],
        "held_up_floating_mm": [round(s["floating_unsupported_mm"], 3) for s in (clean, given, refined)],
        "foot_skate_m_s": [None if v is None else round(v, 4) for v in (sk_c, sk_i, sk_r)],

        "skate_excess_removed": None if excess is None else round(excess, 4),
        "foot_chatter_frames": [s["foot_chatter_frames"] for s in (clean, given, refined)],
        "jitter_ratio_refined": _round(_ratio(refined["jitter_m_s2"], clean["jitter_m_s2"])),
        "jitter_ratio_input": _round(_ratio(given["jitter_m_s2"], clean["jitter_m_s2"])),
        "mpjpe_rr_cm": [round(m["root_relative_m"] * 100, 3) for m in (mpjpe_input, mpjpe_refined)],
        "mpjpe_global_cm": [round(m["global_m"] * 100, 3) for m in (mpjpe_input, mpjpe_refined)],
    }


def skate_on(report, stance_frames) -> float | None:
    """Mean horizontal foot speed (m/s) of an analysed clip on given stance frames [T, F] (the clean clip's inner
    stance frames): where the feet should be planted. A floating input has no stances of its own to measure, and a
    refined clip's own stances may leave out a foot that hops."""
    speeds = report.foot_speed_m_s[stance_frames]
    return float(speeds.mean()) if speeds.size else None


def _round(v, nd=4):
    return None if v is None else round(v, nd)


def row_checks(row: dict) -> dict:
    """Per row, each target met (True/False) or not applicable (None): the per-clip half of the targets; the
    median halves are `suite_summary`'s."""
    f = row["figures"]
    added_jitter = "jitter_rad" in row["artifacts"]
    pose_artifact = any(k in row["artifacts"] for k in POSE_ARTIFACTS)
    jr = f["jitter_ratio_refined"]
    jitter_ok = None if jr is None else jr <= 1.3 and (added_jitter or f["jitter_ratio_input"] is None
                                                        or jr <= f["jitter_ratio_input"])
    rr_in, rr_out = f["mpjpe_rr_cm"]
    return {
        "held_whole": row["held_whole"],
        "skate_excess_removed": None if f["skate_excess_removed"] is None else f["skate_excess_removed"] >= 0.6,
        "foot_chatter": f["foot_chatter_frames"][2] <= f["foot_chatter_frames"][0],
        "jitter_ratio": jitter_ok,
        "mpjpe_rr": rr_out <= 6.0 and (pose_artifact or rr_out <= rr_in),
        "self_penetration": f["self_penetration_max_cm"][2] <= 1.0,
        "ground_penetration": f["ground_penetration_mm"][2] <= 5.0,
        "held_up_floating": f["held_up_floating_mm"][2] <= 5.0,
    }


def suite_summary(rows: list[dict]) -> dict:
    """Over current rows: per target, median and worst value where the target has both, the rows that miss it."""
    def values(get):
        return [v for v in (get(r) for r in rows) if v is not None]

    def spread(vals, worst):
        return None if not vals else {"median": round(statistics.median(vals), 4), "worst": round(worst(vals), 4)}

    out = {"rows": len(rows), "misses": {k: [r["run"] for r in rows if r["checks"][k] is False] for k in TARGETS}}
    skate = values(lambda r: r["figures"]["skate_excess_removed"])
    jitter = values(lambda r: r["figures"]["jitter_ratio_refined"])
    rr = values(lambda r: r["figures"]["mpjpe_rr_cm"][1])
    out["skate_excess_removed"] = spread(skate, min)
    out["jitter_ratio"] = spread(jitter, max)
    out["mpjpe_rr_cm"] = spread(rr, max)
    out["median_met"] = {"skate_excess_removed": None if not skate else statistics.median(skate) >= 0.8,
                         "jitter_ratio": None if not jitter else statistics.median(jitter) <= 1.1,
                         "mpjpe_rr": None if not rr else statistics.median(rr) <= 4.0}
    out["held_whole"] = f"{sum(r['held_whole'] for r in rows)} of {len(rows)}"
    return out


# ----------------------------------------------------------------------------------------------- one run


def one_run(run: SuiteRun, args, run_root: Path) -> dict:
    """Corrupt the run's clean clip, clean it with the main job's defaults, and measure all three clips."""
    from warpclean.train.clean import clean
    from warpclean.train.config import load_config, warp_device

    device = warp_device(args.device)
    clean_clip, given = suite_input(run, device)
    cfg = load_config(args.config)
    cfg.device, cfg.seed = args.device, args.seed
    if args.max_iterations is not None:
        cfg.max_iterations, cfg.max_minutes = args.max_iterations, None
    else:
        cfg.max_minutes, cfg.max_iterations = args.max_minutes, None
    if device == "cpu":  # what `warpclean clean` runs on the CPU
        from warpclean.train.file_job import size_for_device

        size_for_device(cfg, None)
    if args.num_envs:
        cfg.env.num_envs = args.num_envs
    run_dir = run_root / run.name
    t0 = time.monotonic()
    result = clean(given, cfg, run_dir, quiet=not args.progress)
    return row_for(run, clean_clip, given, result, run_dir, time.monotonic() - t0, cfg.env.num_envs, device)


def row_for(run: SuiteRun, clean_clip, given, result, run_dir: Path, wall: float, num_envs: int,
            device: str) -> dict:
    """A suite row of one cleanup (`train.clean.clean`'s result, its run directory) of the run's input: every
    figure against the clean clip, and the targets checked. The refined clip is kept in the run directory."""
    from warpclean.analysis.artifacts import analyze
    from warpclean.analysis.mpjpe import clip_mpjpe
    from warpclean.io.usd_clip import save_clip

    save_clip(result.refined, run_dir / "refined.usda", force=True)  # the input is the suite's to make again
    summary = json.loads((run_dir / "result.json").read_text())
    analysed = [analyze(clean_clip, device), result.before, result.after]
    reports = [r.to_json()["summary"] for r in analysed]
    on_clean = [skate_on(r, analysed[0].foot_skate_frames) for r in analysed]
    own = [s["foot_skate_m_s"] for s in reports]
    skates = (own[0], own[1] if own[1] is not None else on_clean[1], own[2])
    first = summary.get("first_full_play_train_s")
    row = {
        "run": run.name, "source": run.source, "artifacts": run.artifacts, "corrupt_seed": run.seed,
        "frames": clean_clip.frames, "fps": clean_clip.fps, "seconds": round(clean_clip.duration, 3),
        "held_whole": result.lost_at_frame is None, "lost_at_frame": result.lost_at_frame,
        "first_whole_play_train_s": None if first is None else round(first, 1),
        "train_minutes": round(result.train_seconds / 60.0, 3), "iterations": result.iterations,
        "wall_minutes": round(wall / 60.0, 3), "num_envs": num_envs,
        "figures": relative_figures(*reports, clip_mpjpe(given, clean_clip, device),
                                    clip_mpjpe(result.refined, clean_clip, device), skates),
        "foot_skate_on_clean_stances_m_s": [_round(v) for v in on_clean],
        # where the root-relative MPJPE comes from: a pose artifact's limb (as given) or the cleanup's own error
        "mpjpe_rr_per_body_cm": {"input": body_errors_cm(given, clean_clip, device),
                                 "refined": body_errors_cm(result.refined, clean_clip, device)},
        "summaries": dict(zip(("clean", "input", "refined"), reports)),
    }
    row["checks"] = row_checks(row)
    return row


# ------------------------------------------------------------------------------------------ the table's files


def code_commit() -> str:
    """The last commit that touched the code (`CODE_PATHS`), with `-dirty` when the tree differs from it there;
    WARPCLEAN_COMMIT where there is no git (a GPU machine's copy of the tree)."""
    if env := os.environ.get("WARPCLEAN_COMMIT"):
        return env
    try:
        sha = subprocess.run(["git", "log", "-1", "--format=%h", "--", *CODE_PATHS], cwd=ROOT, check=True,
                             capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", *CODE_PATHS], cwd=ROOT, check=True,
                               capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return (sha or "unknown") + ("-dirty" if dirty else "")


def load_table(path: Path) -> dict:
    if not path.is_file():
        return {"rows": {}}
    return json.loads(path.read_text())


def is_fresh(row: dict, commit: str) -> bool:
    """Made by this code commit (a clean tree) from the run's definition as the suite has it now."""
    run = next((r for r in SUITE if r.name == row.get("run")), None)
    return (run is not None and row.get("definition") == run.definition() and row.get("commit") == commit
            and not commit.endswith("-dirty"))


def is_current(row: dict, commit: str) -> bool:
    """A fresh row with figures (an error row is retried by --skip-done and left out of the summary)."""
    return is_fresh(row, commit) and "error" not in row


def _fmt(v, spec=".2f"):
    return "n/a" if v is None else format(v, spec)


def _mark(ok) -> str:
    return "" if ok is None else (" ✓" if ok else " ✗")


def markdown(table: dict, mode: str, commit: str) -> str:
    """The suite's table: one line per row (suite order), stale rows marked, the summary over the current ones."""
    order = [r.name for r in SUITE]
    rows = sorted(table["rows"].values(), key=lambda r: order.index(r["run"]) if r["run"] in order else 99)
    current = [r for r in rows if is_current(r, commit)]
    config = next((r["config"] for r in rows if r.get("config")), None)
    lines = [f"Suite `{mode}` ({MODES.get(mode, '?')} training min a run"
             f"{', config ' + config if config else ', the defaults'}), code commit {commit}: "
             f"{len(current)} current rows of {len(SUITE) if mode == 'full' else len(suite_runs(mode))}"]
    if current:
        s = suite_summary(current)
        sk, jit, rr = s["skate_excess_removed"], s["jitter_ratio"], s["mpjpe_rr_cm"]
        lines += ["", "| target | median | worst | clips missing it |", "|---|---|---|---|"]
        for key, label in TARGETS.items():
            med = worst = ""
            if key == "skate_excess_removed" and sk:
                med, worst = f"{sk['median'] * 100:.0f}%", f"{sk['worst'] * 100:.0f}%"
            elif key == "jitter_ratio" and jit:
                med, worst = f"{jit['median']:.2f}x", f"{jit['worst']:.2f}x"
            elif key == "mpjpe_rr" and rr:
                med, worst = f"{rr['median']:.1f} cm", f"{rr['worst']:.1f} cm"
            elif key == "held_whole":
                med = s["held_whole"]
            if key in s["median_met"]:
                med += _mark(s["median_met"][key])
            missing = ", ".join(s["misses"][key]) or "none"
            lines.append(f"| {label} | {med} | {worst} | {missing} |")
    if failed := [r["run"] for r in rows if is_fresh(r, commit) and "error" in r]:
        lines += ["", f"Runs that failed at this commit (no figures, retried by --skip-done): {', '.join(failed)}"]
    lines += ["", "Per run (clean / input / refined where three; MPJPE input / refined; ✓ ✗ the per-clip target):",
              "", "| run | held whole (training s to the first whole play) | self-pen cm | ground mm | held-up float mm "
              "| skate m/s | excess "
              "removed | chatter frames | jitter x clean in / out | MPJPE rr cm | MPJPE global cm | train min "
              "| card, date, commit |", "|" + "---|" * 13]
    for r in rows:
        stale = "" if is_fresh(r, commit) else " (stale)"
        if "error" in r:
            lines.append(f"| {r['run']}{stale} | error: {r['error']} |" + " |" * 10
                         + f" {r.get('card', '')}, {r.get('date', '')[:10]}, {r.get('commit', '')} |")
            continue
        f, c = r["figures"], r["checks"]
        three = lambda v, spec=".2f": " / ".join(_fmt(x, spec) for x in v)  # noqa: E731
        whole = (f"yes, first at {_fmt(r['first_whole_play_train_s'], '.0f')} s" if r["held_whole"]
                 else f"no, lost at frame {r['lost_at_frame']}")
        lines.append(
            f"| {r['run']}{stale} | {whole}"
            f"{_mark(c['held_whole'])} | {three(f['self_penetration_max_cm'])}{_mark(c['self_penetration'])} | "
            f"{three(f['ground_penetration_mm'], '.1f')}{_mark(c['ground_penetration'])} | "
            f"{three(f['held_up_floating_mm'], '.1f')}{_mark(c['held_up_floating'])} | "
            f"{three(f['foot_skate_m_s'], '.3f')} | {_fmt(f['skate_excess_removed'], '.0%')}"
            f"{_mark(c['skate_excess_removed'])} | {three(f['foot_chatter_frames'], 'd')}{_mark(c['foot_chatter'])}"
            f" | {_fmt(f['jitter_ratio_input'])} / {_fmt(f['jitter_ratio_refined'])}{_mark(c['jitter_ratio'])} | "
            f"{three(f['mpjpe_rr_cm'], '.1f')}{_mark(c['mpjpe_rr'])} | {three(f['mpjpe_global_cm'], '.1f')} | "
            f"{r['train_minutes']:.1f} | {r['card']}, {r['date'][:10]}, {r['commit']} |")
    return "\n".join(lines) + "\n"


def table_name(mode: str, config: Path | None, seed: int = 0) -> str:
    """suite_<mode> for the defaults, suite_<mode>_<config file's stem> for a config over them, `_seed<N>` after
    either for a training seed other than 0: rows of one config or seed never replace another's."""
    return f"suite_{mode}" + ("" if config is None else f"_{Path(config).stem}") + (f"_seed{seed}" if seed else "")


def write_table(out: Path, name: str, mode: str, table: dict, commit: str) -> None:
    from warpclean.atomic import write_text_atomic

    table["mode"] = mode
    write_text_atomic(out / f"{name}.json", json.dumps(table, indent=1) + "\n")
    write_text_atomic(out / f"{name}.md", markdown(table, mode, commit))


def run_root_of(args) -> Path:
    return args.run_root or args.out / "runs"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mode", choices=sorted(MODES), default="full", help="full: every run at 5 training minutes; "
                   "screen: the screening subset at 2 (rows of each mode in their own table)")
    p.add_argument("--runs", help="comma-separated run names (default: the mode's runs)")
    p.add_argument("--skip-done", action="store_true", help="leave out runs that already have a current row")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--max-minutes", type=float, help="training minutes per run (default: the mode's)")
    budget.add_argument("--max-iterations", type=int, help="PPO iterations per run instead (tests)")
    p.add_argument("--num-envs", type=int, help="parallel worlds (default: the config's 4096; on the CPU, "
                                                "warpclean clean's 32)")
    p.add_argument("--device", default=None, help="cuda:0 or cpu (default: cuda:0 when a GPU is present)")
    p.add_argument("--seed", type=int, default=0, help="training seed (the inputs' seeds are the suite's)")
    p.add_argument("--config", type=Path, help="TOML over the CleanConfig defaults (benchmarks/configs/ppo_*.toml)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "suite")
    p.add_argument("--run-root", type=Path, default=None, help="run directories (default: OUT/runs)")
    p.add_argument("--progress", action="store_true", help="show clean()'s progress bar")
    p.add_argument("--render", action="store_true", help="only rewrite the Markdown from the JSON")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    commit = code_commit()
    name = table_name(args.mode, args.config, args.seed)
    table = load_table(args.out / f"{name}.json")
    if args.render:
        write_table(args.out, name, args.mode, table, commit)
        print(markdown(table, args.mode, commit))
        return 0

    import torch
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    if args.device is None:
        args.device = "cuda:0" if torch.cuda.is_available() else "cpu"
    if args.max_minutes is None and args.max_iterations is None:
        args.max_minutes = MODES[args.mode]
    card = torch.cuda.get_device_name(0) if args.device.startswith("cuda") else platform.processor() or "cpu"
    runs = suite_runs(args.mode, args.runs)
    if args.skip_done:
        runs = [r for r in runs if not is_current(table["rows"].get(r.name, {}), commit)]
    # where rows and run directories go changes no figure, and names the machine: left out of the record
    given, kept = list(argv if argv is not None else sys.argv[1:]), []
    while given:
        arg = given.pop(0)
        if arg in ("--out", "--run-root"):
            given = given[1:]
        elif not arg.startswith(("--out=", "--run-root=")):
            kept.append(arg)
    command = " ".join(["bench_suite.py"] + kept)
    failed = 0
    for k, run in enumerate(runs):
        print(f"[{k + 1}/{len(runs)} {run.name}] {run.source} {run.artifacts} seed {run.seed}", flush=True)
        try:
            row = one_run(run, args, run_root_of(args))
        except Exception as err:  # one failed run must not lose the others' rows
            traceback.print_exc()
            message = f"{type(err).__name__}: {err}".splitlines()[0]
            row = {"run": run.name, "error": message.replace(str(run_root_of(args)) + os.sep, "")}
            failed += 1
        row.update(definition=run.definition(), commit=commit, card=card,
                   date=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                   command=command, mode=args.mode, config=None if args.config is None else args.config.name,
                   seed=args.seed)
        table = load_table(args.out / f"{name}.json")  # another call may have added rows meanwhile
        table["rows"][run.name] = row
        write_table(args.out, name, args.mode, table, commit)
        if "error" not in row:
            f = row["figures"]
            print(f"[{run.name}] whole {row['held_whole']} (first {row['first_whole_play_train_s']} s), skate "
                  f"{f['foot_skate_m_s']} excess removed {f['skate_excess_removed']}, chatter "
                  f"{f['foot_chatter_frames']}, jitter x{f['jitter_ratio_refined']}, MPJPE rr {f['mpjpe_rr_cm']} cm",
                  flush=True)
    print(markdown(table, args.mode, commit))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
