"""Where a re-clean's starting playback slides: the bench's keys (`bench_reclean.default_keys`) on a first run's
refined clip, played by the previous policy with no training (iteration 0, the warm re-clean's first check), and the
stance frames whose foot moves faster than the analysis' skate speed, beside the blend windows.

    python benchmarks/where_reclean_slides.py --first-run FIRST_RUN --out DIR [--device cpu]

Why: the warm re-clean's first checks on the 20-s walk fail only on "artifacts not worse" (foot_skate_ratio 0 ->
0.021 against a slack of 0.02, RESULTS session 40); this says which frames those are.
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_reclean  # noqa: E402

from warpclean.analysis.artifacts import analyze  # noqa: E402
from warpclean.atomic import write_text_atomic  # noqa: E402
from warpclean.io.usd_clip import load_clip  # noqa: E402
from warpclean.keys import inside_windows  # noqa: E402
from warpclean.train.reclean import reclean  # noqa: E402


def sliding(report) -> list[tuple[int, str]]:
    """(frame, character/foot) of the stance frames the skate figures measure whose foot moves faster than the
    skate speed."""
    mask = report.foot_skate_frames & (report.foot_speed_m_s > report.skate_speed_m_s)
    return [(int(f), "/".join(report.foot_names[k])) for f, k in np.argwhere(mask)]


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    idx = np.flatnonzero(mask)
    return [(int(r[0]), int(r[-1])) for r in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if r.size]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--first-run", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True, help="run directory of the iteration-0 re-clean")
    p.add_argument("--device", default="cpu")
    p.add_argument("--no-key-feedforward", dest="key_feedforward", action="store_false",
                   help="the keyed joints' velocity not fed into their PD targets (bench_reclean.py's flag)")
    a = p.parse_args()
    refined = load_clip(str(a.first_run / "refined.usda"))
    layer = bench_reclean.default_keys(refined)
    # The bench's defaults (bench_reclean.py's arguments), warm, no training.
    args = argparse.Namespace(key_start_weight=1.0, key_action_std=0.0, action_std=0.0, observation_clip=3.0,
                              observe="previous", key_feedforward=a.key_feedforward, pd_base="previous",
                              start_velocity="previous", key_correction_gain=1.0, replay_before_keys=True,
                              position_k=None, reward=None, critic_warmup=0, device=a.device, seed=0)
    rcfg, cfg = bench_reclean.reclean_configs(a.first_run, True, args, 1.0)
    cfg.max_minutes, cfg.max_iterations = None, 0
    res = reclean(refined, layer, a.first_run, a.out, rcfg, cfg, quiet=True)
    out = {"checks": res.checks.to_json(),
           "sliding": {name: sliding(rep) for name, rep in
                       (("previous", res.before), ("replayed", res.after),
                        ("keyed_reference", analyze(res.blended, device=a.device)))},
           "stance_frames": {"previous": int(res.before.foot_skate_frames.sum()),
                             "replayed": int(res.after.foot_skate_frames.sum())},
           "blend_windows": runs(inside_windows(layer, refined, rcfg.window_s)),
           "keys": {f"{n}/{j}": [int(f) for f in k.frames] for n, js in layer.keys.items() for j, k in js.items()}}
    write_text_atomic(a.out / "where_slides.json", json.dumps(out, indent=1))
    for line in res.checks.lines():
        print(line)
    print(json.dumps({k: out[k] for k in ("sliding", "blend_windows", "keys")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
