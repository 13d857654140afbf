"""How far a re-clean's keys take the previous policy's observations outside its normaliser, and whether clipping them
lets the previous policy, untrained, play the keyed clip (benchmarks/RESULTS.md; `RecleanCfg.observation_clip`).

    python benchmarks/obs_outside_normaliser.py --first-run RUN --out DIR [--clips 0 5 3] [--device cpu]

RUN is a run directory (the bench's step 1, as for bench_reclean.py) with its refined clip; the keys are
bench_reclean's default keys. For each clip C (0: none) a warm re-clean with no training and
`RecleanCfg.observation_clip` C plays the clip (its iteration-0 check and its result), and the script prints where
tracking was lost. It does the same with null keys (the clip's own rotations at the keyed frames: what the clip
does to the previous policy's own playback). DIR/obs_z.json has, for each, the largest normalised |z| (before
the clip) of every step and where it is.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_reclean as br  # noqa: E402

import warpclean.train.clean as clean_module  # noqa: E402
from warpclean.atomic import write_text_atomic  # noqa: E402
from warpclean.train import runner  # noqa: E402
from warpclean.keys.reclean import RecleanCfg, reclean, warm_start_config  # noqa: E402

EPS = 1e-2  # rsl-rl's EmpiricalNormalization


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--first-run", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--clips", type=float, nargs="+", default=[0.0, 5.0, 3.0])
    p.add_argument("--device", default="cpu")
    args = p.parse_args()
    refined = br.load(str(args.first_run / "refined.usda"))
    layer = br.default_keys(refined)
    start = warm_start_config(args.first_run)  # the actor a warm start plays: its best evaluated one
    saved = torch.load(start.init_actor or start.init_policy, weights_only=False)
    actor = saved.get("actor_state_dict", saved)
    mean, std = actor["obs_normalizer._mean"][0], actor["obs_normalizer._std"][0]
    play = runner.rollout
    seen: list[np.ndarray] = []

    def recorded_playback(env, policy, *a, **k):
        """The re-clean's first playback (its iteration-0 check) with its normalised inputs recorded (before the
        re-clean's own clip, `RecleanCfg.observation_clip`)."""
        record = not seen

        def wrapped(obs):
            if record:
                x = obs["policy"]
                seen.append(((x[0] - mean.to(x)) / (std.to(x) + EPS)).abs().cpu().numpy())
            return policy(obs)
        return play(env, wrapped, *a, **k)

    runner.rollout = clean_module.rollout = recorded_playback
    report = {}
    for c in args.clips:
        cases = [("keys", layer), ("null_keys", br.null_keys(layer, refined))]
        for name, keys in cases:
            seen.clear()
            cfg = warm_start_config(args.first_run)
            cfg.max_iterations, cfg.device = 0, args.device
            run_dir = args.out / f"clip{c:g}_{name}"
            reclean(refined, keys, args.first_run, run_dir, RecleanCfg(observation_clip=c or None), cfg, quiet=True)
            ev = json.loads((run_dir / "progress.json").read_text())["evaluations"][0]
            z = np.stack(seen)
            checks = json.loads((run_dir / "reclean.json").read_text())["checks"]  # its one playback's
            report[f"clip{c:g}_{name}"] = {"lost_at_step": ev["lost_at_step"], "playback_score": ev["playback_score"],
                                           "outside_mpjpe_m": checks.get("outside_mpjpe_m"),
                                           "max_key_error_deg": checks.get("max_key_error_deg"),
                                           "max_z_per_step": np.round(z.max(1), 2).tolist(),
                                           "argmax_index_per_step": z.argmax(1).tolist()}
            print(f"clip {c:g} {name}: lost at step {ev['lost_at_step']}, outside the windows "
                  f"{100 * checks.get('outside_mpjpe_m', float('nan')):.2f} cm, largest |z| first step "
                  f"{z[0].max():.1f}, median over steps {np.median(z.max(1)):.1f}", flush=True)
    write_text_atomic(args.out / "obs_z.json", json.dumps(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
