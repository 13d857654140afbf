"""The tracking prior against random networks on the suite (issue 51): the same clips, card and budgets, one table.

For every suite run (`bench_suite.py`'s inputs) and both starts, scratch and the prior (`--prior PRIOR.pt`, a
`warpclean prior` policy), one cleanup is trained to each budget in turn (1, 2, then 5 training minutes by default:
one run resumed to the next total), and after each the refined clip is measured as the suite measures it
(`bench_suite.row_for`): held whole, the training time to the first whole play (evaluations every `--eval-every`
seconds), and every quality figure with its target checked. The prior alone (no fine-tuning: 0 iterations) is
played once on every run. Rows accumulate in `--out/prior_vs_scratch.json` (+ `.md`), each with its commit, card,
date and the prior file's name.

    PYTHONPATH=src python benchmarks/bench_prior.py --prior PRIOR.pt [--runs walk_all,...] [--budgets 1,2,5]
        [--eval-every 5] [--device cuda:0|cpu] [--num-envs N] [--out DIR] [--run-root DIR]
    CPU end to end: --runs walk_drift --budgets 0.02 --num-envs 2 --device cpu --prior P.pt --out /tmp/prior
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))

import bench_suite as bs  # noqa: E402

STARTS = ("scratch", "prior")
TABLE = "prior_vs_scratch"


def row_key(run: str, start: str, minutes: float | None) -> str:
    """A row's key: run, start and budget ("alone" for the prior without fine-tuning)."""
    return f"{run}|{start}|{'alone' if minutes is None else f'{minutes:g}'}"


def cleanup_config(args, prior: Path | None, minutes: float | None):
    """The main job's defaults over `args`' device and size, from `prior` (or random networks), trained for
    `minutes` in total (None: no training, the start policy played once)."""
    from warpclean.train.config import CleanConfig
    from warpclean.train.file_job import size_for_device

    cfg = CleanConfig(device=args.device, eval_every_s=args.eval_every)
    cfg.init_policy = None if prior is None else str(prior)
    if minutes is None:
        cfg.max_iterations, cfg.max_minutes = 0, None
    else:
        cfg.max_minutes, cfg.max_iterations = minutes, None
    size_for_device(cfg, args.num_envs, cpu=not args.device.startswith("cuda"))
    return cfg


def runs_of(run, args, prior: Path):
    """(key, start, minutes, resume) of every cleanup of one suite run, in the order they train."""
    yield row_key(run.name, "prior", None), "prior", None, False
    for start in STARTS:
        for k, minutes in enumerate(args.budgets):
            yield row_key(run.name, start, minutes), start, minutes, k > 0


def markdown(table: dict, commit: str) -> str:
    rows = table["rows"]
    lines = [f"# Prior against scratch (bench_prior.py), code commit {commit}", "",
             "| run | start | training min | held whole (first whole play, training s) | skate excess removed | "
             "chatter (clean) | jitter x clean | MPJPE rr cm (input) | every target | card, date, commit |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(rows, key=lambda k: (k.split("|")[0], k.split("|")[1], k.split("|")[2])):
        r = rows[key]
        run, start, budget = key.split("|")
        stale = "" if r.get("commit") == commit else " (stale)"
        if "error" in r:
            lines.append(f"| {run}{stale} | {start} | {budget} | error: {r['error']} | | | | | | |")
            continue
        f = r["figures"]
        whole = ("yes" if r["held_whole"] else f"no, lost at frame {r['lost_at_frame']}") + (
            f" ({r['first_whole_play_train_s']})" if r.get("first_whole_play_train_s") is not None else "")
        ex = f["skate_excess_removed"]
        lines.append(
            f"| {run}{stale} | {start} | {budget} | {whole} | {'n/a' if ex is None else f'{100 * ex:.0f}%'} | "
            f"{f['foot_chatter_frames'][2]} ({f['foot_chatter_frames'][0]}) | {bs._fmt(f['jitter_ratio_refined'])} | "
            f"{bs._fmt(f['mpjpe_rr_cm'][1], '.1f')} ({bs._fmt(f['mpjpe_rr_cm'][0], '.1f')}) | "
            f"{'yes' if all(v is not False for v in r['checks'].values()) else 'no'} | "
            f"{r['card']}, {r['date'][:10]}, {r['commit']} |")
    alone = [r for k, r in rows.items() if k.endswith("|alone") and "error" not in r and r.get("commit") == commit]
    if alone:
        lines += ["", f"The prior alone (no fine-tuning) holds {sum(r['held_whole'] for r in alone)} of "
                      f"{len(alone)} current runs whole."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--prior", type=Path, required=True, help="the prior's policy (`warpclean prior -o`)")
    p.add_argument("--runs", help="comma-separated suite runs (default: the screening subset)")
    p.add_argument("--budgets", default="1,2,5", help="training minutes each start is measured at, in order")
    p.add_argument("--eval-every", type=float, default=5.0, help="seconds of training between playbacks (the "
                                                                  "first whole play's resolution; default 5)")
    p.add_argument("--device", default=None, help="cuda:0 or cpu (default: cuda:0 when a GPU is present)")
    p.add_argument("--num-envs", type=int, help="parallel worlds (default: the main job's)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "suite")
    p.add_argument("--run-root", type=Path, default=None, help="run directories (default: OUT/prior_runs)")
    args = p.parse_args(argv)
    args.budgets = [float(b) for b in args.budgets.split(",") if b.strip()]
    if not args.prior.is_file():
        raise SystemExit(f"bench_prior: {args.prior}: no such policy file")
    import torch

    from warpclean.atomic import write_text_atomic
    from warpclean.train.clean import clean
    from warpclean.train.config import warp_device

    args.device = args.device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    device = warp_device(args.device)
    card = torch.cuda.get_device_name(0) if device.startswith("cuda") else platform.processor() or "cpu"
    commit = bs.code_commit()
    root = args.run_root or args.out / "prior_runs"
    args.out.mkdir(parents=True, exist_ok=True)
    for run in bs.suite_runs("screen", args.runs):
        clean_clip, given = bs.suite_input(run, device)
        for key, start, minutes, resume in runs_of(run, args, args.prior):
            print(f"[{key}]", flush=True)
            cfg = cleanup_config(args, args.prior if start == "prior" else None, minutes)
            run_dir = root / f"{run.name}_{start}{'_alone' if minutes is None else ''}"
            t0 = time.monotonic()
            try:
                result = clean(given, cfg, run_dir, resume=resume, quiet=True)
                row = bs.row_for(run, clean_clip, given, result, run_dir, time.monotonic() - t0,
                                 cfg.env.num_envs, device)
            except Exception as err:  # one failed cleanup must not lose the others' rows
                row = {"run": run.name, "error": f"{type(err).__name__}: {err}".splitlines()[0]}
            row.update(start=start, budget_minutes=minutes, prior=args.prior.name, commit=commit, card=card,
                       date=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                       definition=run.definition())
            table = bs.load_table(args.out / f"{TABLE}.json")
            table["rows"][key] = row
            write_text_atomic(args.out / f"{TABLE}.json", json.dumps(table, indent=1) + "\n")
            write_text_atomic(args.out / f"{TABLE}.md", markdown(table, commit))
    print(markdown(bs.load_table(args.out / f"{TABLE}.json"), commit))
    return 0


if __name__ == "__main__":
    sys.exit(main())
