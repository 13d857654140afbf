"""Cleanup benchmark: shared DeepMimic clips corrupted by `warpclean corrupt`, cleaned by `warpclean.train.clean`.

Runs (the issue's eight): walk, run, jump and kick each with all artifacts together (`--only all`), and the walk with
each artifact on its own; both sets by default. `--only single` gives each named clip with each artifact on its own,
and `--runs` picks any of either set (`--runs jump_smooth_root`). Artifacts: arm penetration 5 cm, stance feet
sliding at 0.3 m/s, root height low-passed (Gaussian, FWHM 0.5 s: it removes the walk's step bounce and most of the
run's, keeps a jump's crouch and flight partly), +5 cm float; no jitter.

    PYTHONPATH=src python benchmarks/bench_cleanup.py [--clips walk,run,jump,kick] [--only all|single|both]
        [--max-minutes 10] [--num-envs 4096] [--device cuda:0|cpu] [--loop-seconds 4] [--out DIR]
    CPU smoke check: --clips walk --only all --max-minutes 0.2 --num-envs 2 --device cpu
    CPU figures: --device cpu (warpclean clean's CPU settings: MuJoCo C, 32 worlds x 24 steps)
    Longer budgets: --resume continues the run directories under --out from their last checkpoint to a new
        --max-minutes of training in all; the row's wall minutes are the sum over the calls

Clips: DeepMimic's looping clips ("Loop": "wrap": walk, run, jump) are tiled, cycle after cycle with the cycle's
root displacement and turn carried on and a 0.1 s blend over each seam's pose jump, to at least --loop-seconds
(the run is 0.83 s as shipped, under `clean`'s 1 s minimum; 0 turns tiling off); the kick ("none") is used as it is.
The clean (tiled) clip is the reference for MPJPE.

Per run, one JSON in --out (and `cleanup.md`, a Markdown table of all runs there): wall minutes of `clean()` (cold
start + training + rollout + analyses), training minutes and iterations, cold-start seconds (clip analysis, reference
and env construction, i.e. time to the first iteration), whether the whole clip played without termination
(`lost_at_frame` is None), the artifact summaries of the clean original, the corrupted input and the refined clip,
and MPJPE of the refined clip against the clean original (global and root-relative, `warpclean.analysis.mpjpe`).
The training time until the policy first plays the whole clip comes from `clean()`'s periodic deterministic
evaluations (`CleanConfig.eval_every_s`, every 30 s of training by default; null when it never did).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))

import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING

from warpclean.clip import Clip  # noqa: E402
from warpclean.edit.corrupt import CorruptConfig, corrupt_clip  # noqa: E402
from warpclean.io.deepmimic import load_deepmimic  # noqa: E402
from warpclean.edit.loop import loop_clip  # noqa: E402

# ../shared beside the checkout; WARPCLEAN_DEEPMIMIC_DIR where it is elsewhere (the GPU machine gets a carried copy)
DEEPMIMIC = Path(os.environ.get("WARPCLEAN_DEEPMIMIC_DIR",
                                ROOT.parent / "shared" / "data" / "motions" / "deepmimic"))
ALL = dict(arm_penetration_m=0.05, slide_m_s=0.3, smooth_root_s=0.5, float_m=0.05)
# capture faults beyond the issue's four, by name only (`--runs walk_sink,walk_pop`): the feet 8 cm under the floor
# (the start lift) and a lost track's 0.5-m jumps (the pop repair)
EXTRA = {"sink": dict(sink_m=0.08), "pop": dict(pop_m=0.5)}
SUMMARY = ("self_penetration_max_m", "ground_penetration_mm", "floating_mm", "floating_unsupported_mm",
           "foot_skate_m_s", "foot_skate_ratio", "jitter_m_s2", "pop_frames")


def plan(clips: list[str], only: str) -> list[tuple[str, str, dict]]:
    """(run name, clip, corrupt kwargs) in the issue's order: corrupted clips with all artifacts first."""
    runs = []
    if only in ("all", "both"):
        runs += [(f"{c}_all", c, dict(ALL)) for c in clips]
    # the issue's single-artifact runs are the walk's; --only single gives them for every clip named (jump_float)
    single = clips if only == "single" else []
    if only == "both" and "walk" in clips:
        single = ["walk"]
    short = {"arm_penetration_m": "arm", "slide_m_s": "slide", "smooth_root_s": "smooth_root", "float_m": "float"}
    for c in single:
        runs += [(f"{c}_{short[k]}", c, {k: v}) for k, v in ALL.items()]
    return runs


def every_run(clips: list[str]) -> list[tuple[str, str, dict]]:
    """Every run `--runs` may name for these clips: each with all artifacts, then each with one of them, then the
    EXTRA faults."""
    return plan(clips, "all") + plan(clips, "single") + [(f"{c}_{k}", c, dict(v)) for c in clips
                                                         for k, v in EXTRA.items()]


def load_clean_clip(name: str, loop_seconds: float) -> Clip:
    """The shared DeepMimic clip humanoid3d_<name>.txt, tiled to at least `loop_seconds` (the MPJPE reference)."""
    return loop_clip(load_deepmimic(DEEPMIMIC / f"humanoid3d_{name}.txt"), loop_seconds)


def corrupted(clean: Clip, artifacts: dict, seed: int, device: str) -> Clip:
    """The run's input: `clean` with the run's artifacts put in by `warpclean corrupt`."""
    return corrupt_clip(clean, CorruptConfig(**artifacts, seed=seed, device=device))


def one_run(name: str, clean_clip: Clip, kwargs: dict, args, out_dir: Path) -> dict:
    from warpclean.analysis.artifacts import analyze
    from warpclean.analysis.mpjpe import clip_mpjpe, per_body_mpjpe
    from warpclean.io.usd_clip import save_clip
    from warpclean.train.clean import clean
    from warpclean.train.config import load_config

    device = "cuda:0" if args.device.startswith("cuda") else "cpu"
    bad = corrupted(clean_clip, kwargs, args.seed, device)
    cfg = load_config(args.config)
    cfg.device, cfg.seed = args.device, args.seed
    cfg.max_minutes, cfg.max_iterations = args.max_minutes, None
    if device == "cpu":  # what `warpclean clean` runs on the CPU
        from warpclean.train.file_job import size_for_device

        size_for_device(cfg, None)
    if args.num_envs:
        cfg.env.num_envs = args.num_envs
    run_dir = out_dir / "runs" / name
    previous = out_dir / f"{name}.json"
    if args.replay:  # no training: the run's policy played back again with today's playback
        progress = json.loads((run_dir / "progress.json").read_text())
        cfg.max_iterations = progress["iterations"]
        old = json.loads(previous.read_text())
    if args.resume:  # more training for the same run: what it had reached so far goes into the row
        if not (run_dir / "checkpoints" / "latest.pt").is_file() or not previous.is_file():
            raise FileNotFoundError(f"--resume: no checkpoint or row of run {name} under {out_dir}")
        earlier = json.loads(previous.read_text())
    t0 = time.monotonic()
    result = clean(bad, cfg, run_dir, quiet=not args.progress, resume=args.replay or args.resume)
    wall = time.monotonic() - t0
    summary = json.loads((run_dir / "result.json").read_text())
    err = clip_mpjpe(result.refined, clean_clip, device)
    err_input = clip_mpjpe(bad, clean_clip, device)
    # which bodies the root-relative MPJPE comes from (the artifact's limbs or the whole pose), and the refined clip
    # itself, so a GPU call brings back what a later look needs
    per_body = {}
    for which, c in (("refined", result.refined), ("corrupted", bad)):
        (errors,) = per_body_mpjpe(c, clean_clip, device).values()  # one character
        per_body[which] = {body: round(e, 4) for body, e in errors.items()}
    save_clip(result.refined, run_dir / "refined.usda", force=True)
    if args.replay:
        old.update(whole_clip_played=result.lost_at_frame is None, lost_at_frame=result.lost_at_frame,
                   max_relaxed_error_m=round(result.max_relaxed_error_m, 4), after=_summary(result.after),
                   mpjpe_refined_m={k: round(v, 4) for k, v in err.items()}, mpjpe_rr_per_body_m=per_body,
                   replayed={"date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                             "after_before_replay": old["after"], "whole_clip_played_before_replay":
                             old["whole_clip_played"], "mpjpe_refined_before_replay": old["mpjpe_refined_m"]})
        return old
    row = {
        "run": name, "clip": clean_clip.name, "frames": clean_clip.frames, "fps": clean_clip.fps,
        "seconds": round(clean_clip.duration, 3), "looped": clean_clip.meta.get("looped"), "artifacts": kwargs,
        "corruption_frames": {k: v for k, v in bad.meta["corruptions"]["artifacts"].items()},
        "wall_minutes": round(wall / 60.0, 3), "train_minutes": round(result.train_seconds / 60.0, 3),
        "iterations": result.iterations, "env_steps": summary.get("env_steps"),
        "cold_start_s": round(summary["cold_start_s"], 2), "whole_clip_played": result.lost_at_frame is None,
        "lost_at_frame": result.lost_at_frame, "max_relaxed_error_m": round(result.max_relaxed_error_m, 4),
        "first_full_play_train_minutes": (None if summary.get("first_full_play_train_s") is None
                                          else round(summary["first_full_play_train_s"] / 60.0, 3)),
        "clean": _summary(analyze(clean_clip, device)), "before": _summary(result.before),
        "after": _summary(result.after),
        # where the refined clip penetrates most (run_all's 2.0 cm was its last frame alone: benchmarks/RESULTS.md)
        "self_penetration_worst_frame_after": int(np.asarray(result.after.self_penetration_m).max(axis=1).argmax()),
        "mpjpe_refined_m": {k: round(v, 4) for k, v in err.items()},
        "mpjpe_corrupted_m": {k: round(v, 4) for k, v in err_input.items()},
        "mpjpe_rr_per_body_m": per_body,
        "num_envs": cfg.env.num_envs, "max_minutes": args.max_minutes, "device": args.device,
    }
    if args.resume:
        row["wall_minutes"] = round(earlier["wall_minutes"] + wall / 60.0, 3)  # the run's wall time is the sum
        row["resumed_from"] = {k: earlier.get(k) for k in ("train_minutes", "iterations", "wall_minutes",
                                                            "whole_clip_played", "lost_at_frame", "date")}
    return row


def _summary(report) -> dict:
    s = report.to_json()["summary"]
    return {k: s[k] for k in SUMMARY}


def worst_frame(row: dict) -> str:
    """' (frame F of T)' where the refined clip penetrates itself most, when it does at all (rows that record it)."""
    f = row.get("self_penetration_worst_frame_after")
    return "" if f is None or row["after"]["self_penetration_max_m"] <= 0 else f" (frame {f} of {row['frames']})"


def fmt(v, spec=".3g") -> str:
    return "n/a" if v is None else format(v, spec)


def markdown(rows: list[dict], header: str) -> str:
    lines = [header, "", "| run | s | wall min | train min | iters | cold s | whole clip | self-pen cm before/after "
             "| skate m/s clean/before/after | ground pen mm after | floating mm clean/after | held-up floating mm "
             "clean/after | MPJPE rr cm | MPJPE global cm |", "|" + "---|" * 14]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['run']} | | | | | | error: {r['error']} | | | | | | | |")
            continue
        b, a, c = r["before"], r["after"], r["clean"]
        lines.append(
            f"| {r['run']} | {r['seconds']:.1f} | {r['wall_minutes']:.2f} | {r['train_minutes']:.2f} | "
            f"{r['iterations']} | {r['cold_start_s']:.0f} | "
            f"{'yes' if r['whole_clip_played'] else 'no (frame %s)' % r['lost_at_frame']} | "
            f"{b['self_penetration_max_m'] * 100:.1f} / {a['self_penetration_max_m'] * 100:.1f}{worst_frame(r)} | "
            f"{fmt(c['foot_skate_m_s'])} / {fmt(b['foot_skate_m_s'])} / {fmt(a['foot_skate_m_s'])} | "
            f"{a['ground_penetration_mm']:.1f} | {c['floating_mm']:.1f} / {a['floating_mm']:.1f} | "
            f"{fmt(c.get('floating_unsupported_mm'), '.1f')} / {fmt(a.get('floating_unsupported_mm'), '.1f')} | "
            f"{r['mpjpe_refined_m']['root_relative_m'] * 100:.1f} | "
            f"{r['mpjpe_refined_m']['global_m'] * 100:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    import torch

    from warpclean.atomic import write_text_atomic

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--clips", default="walk,run,jump,kick", help="DeepMimic clip names (humanoid3d_<name>.txt)")
    p.add_argument("--only", choices=["all", "single", "both"], default="both",
                   help="all: each clip with all artifacts; single: the walk with each artifact alone; both")
    p.add_argument("--max-minutes", type=float, default=10.0, help="training budget per run, minutes")
    p.add_argument("--num-envs", type=int, default=None, help="parallel worlds (default: the env config's 4096; "
                   "on the CPU, warpclean clean's 32)")
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    p.add_argument("--loop-seconds", type=float, default=4.0, help="tile looping clips to at least this long (s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", type=Path, help="TOML over the CleanConfig defaults (benchmarks/configs/ppo_*.toml)")
    p.add_argument("--runs", help="comma-separated run names to do (default: the whole plan)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "cleanup")
    p.add_argument("--progress", action="store_true", help="show clean()'s progress bar")
    p.add_argument("--replay", action="store_true", help="no training: play the policies of the runs already in "
                   "--out back again (after a change to the playback) and update their rows")
    p.add_argument("--resume", action="store_true", help="continue the runs already in --out from their last "
                   "checkpoint to --max-minutes of training in all, and rewrite their rows")
    args = p.parse_args(argv)
    if args.resume and args.replay:
        p.error("--replay plays the runs back without training; --resume trains them on")

    args.out.mkdir(parents=True, exist_ok=True)
    names = [c.strip() for c in args.clips.split(",") if c.strip()]
    runs = plan(names, args.only)
    if args.runs:  # any run of the named clips: with all artifacts or one of them (jump_smooth_root)
        keep = set(args.runs.split(","))
        runs = [r for r in every_run(names) if r[0] in keep]
        if missing := keep - {r[0] for r in runs}:
            p.error(f"no such run for clips {args.clips}: {', '.join(sorted(missing))}")
    clips = {}
    for c in {clip for _, clip, _ in runs}:
        clips[c] = load_clean_clip(c, args.loop_seconds)
    device_name = torch.cuda.get_device_name(0) if args.device.startswith("cuda") else platform.processor() or "cpu"
    rows = []
    for name, c, kwargs in runs:
        print(f"[{name}] {clips[c].frames} frames ({clips[c].duration:.1f} s), {kwargs}", flush=True)
        try:
            row = one_run(name, clips[c], kwargs, args, args.out)
        except Exception as err:  # one failed run must not lose the others' figures
            traceback.print_exc()
            row = {"run": name, "error": f"{type(err).__name__}: {err}".splitlines()[0]}
        if not args.replay:
            row.update(date=datetime.now(timezone.utc).isoformat(timespec="seconds"), card=device_name,
                       command=" ".join([Path(sys.argv[0]).name] + (argv if argv is not None else sys.argv[1:])))
        write_text_atomic(args.out / f"{name}.json", json.dumps(row, indent=1) + "\n")
        rows.append(row)
        if "error" not in row:
            print(f"[{name}] wall {row['wall_minutes']:.2f} min, whole clip {row['whole_clip_played']}, "
                  f"MPJPE rr {row['mpjpe_refined_m']['root_relative_m']:.3f} m, after {row['after']}", flush=True)
    header = (f"Cleanup benchmark, {device_name}, {datetime.now(timezone.utc).date()}, --max-minutes "
              f"{args.max_minutes} --num-envs {args.num_envs or 'default'} --loop-seconds {args.loop_seconds}")
    table = markdown(rows, header)
    write_text_atomic(args.out / "cleanup.md", table)
    print(table)
    return 0 if all("error" not in r for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
