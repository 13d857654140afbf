"""Cold and warm start of the main job: how long `scripts/train.py` takes before its first PPO iteration with an
empty Warp kernel cache (a fresh machine: every Warp, Newton and mujoco-warp kernel compiled) and again with the
cache it filled.

    PYTHONPATH=src python benchmarks/bench_cold_start.py [--device cpu|cuda:0] [--out FILE.json]

Each start is one `scripts/train.py` process on the demo clip from random networks, one iteration; the time before
the first iteration is the run's imports, set-up (the input's analysis, the reference, the env: scene build and, on
a GPU, graph capture) and the runner's set-up (`result.json`'s `wall_phases_s`). Results go to
benchmarks/results/cold_start_<device kind>.json (card, date, command, both starts' phases).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEFORE_FIRST_ITERATION = ("imports", "setup", "runner_setup")
# train.py run with Warp's module loads timed: what still compiles one by one at first launch after the preload
TIMED_LOADS = """
import json, sys, time
from warp._src import context
loads, load = [], context.Module.load
def timed(self, *a, **k):
    t = time.perf_counter(); out = load(self, *a, **k); loads.append((self.name, time.perf_counter() - t)); return out
context.Module.load = timed
sys.argv = sys.argv[1:]
sys.path.insert(0, sys.argv[0].rsplit('/', 1)[0])
import train
try:
    code = train.main(sys.argv[1:])
finally:
    slow = sorted((x for x in loads if x[1] > 0.5), key=lambda x: -x[1])
    json.dump([[n, round(t, 2)] for n, t in slow], open(LOG, 'w'))
sys.exit(code)
"""


def with_our_sources() -> dict:
    """This process's environment with our sources first on PYTHONPATH (the caller's paths kept: a GPU machine's
    staged stack is there)."""
    return dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))


def one_start(clip: Path, run_dir: Path, cache: Path, device: str) -> dict:
    env = dict(with_our_sources(), WARP_CACHE_PATH=str(cache))
    log = run_dir / "module_loads.json"
    cmd = [sys.executable, "-c", TIMED_LOADS.replace("LOG", repr(str(log))), str(ROOT / "scripts" / "train.py"),
           "--usd", str(clip), "-o", str(run_dir / "out.usda"),
           "--run-dir", str(run_dir), "--max-iterations", "1", "--from-scratch", "--device", device, "--force",
           "--quiet"]
    run_dir.mkdir(parents=True)
    t0 = time.monotonic()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.monotonic() - t0
    if done.returncode != 0:
        raise RuntimeError(f"train.py exited {done.returncode}: {done.stderr.strip()[-1500:]}")
    phases = json.loads((run_dir / "result.json").read_text())["wall_phases_s"]
    return {"process_wall_s": round(wall, 2), "phases_s": phases,
            "before_first_iteration_s": round(sum(phases.get(k, 0.0) for k in BEFORE_FIRST_ITERATION), 2),
            # the notice names the cache directory, a temporary path of this machine: kept out of the record
            "notice": next((line.replace(str(cache), "<kernel cache>") for line in done.stderr.splitlines()
                            if "first run on this machine" in line), None),
            "module_loads_over_0_5_s": json.loads(log.read_text())}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default=None, help="cpu or cuda:0 (default: cuda:0 when a GPU is present)")
    p.add_argument("--out", type=Path, help="result file (default benchmarks/results/cold_start_<cpu|gpu>.json)")
    p.add_argument("--cache", type=Path, help="an empty or absent kernel cache directory to fill and keep (later "
                   "runs on this machine start warm); default: a temporary one")
    args = p.parse_args(argv)
    import torch

    device = args.device or ("cuda:0" if torch.cuda.is_available() else "cpu")
    card = torch.cuda.get_device_name(0) if device.startswith("cuda") else f"{os.cpu_count()}-core CPU"
    kind = "gpu" if device.startswith("cuda") else "cpu"
    out = args.out or ROOT / "benchmarks" / "results" / f"cold_start_{kind}.json"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        clip = tmp / "demo.usda"
        subprocess.run([sys.executable, "-m", "warpclean", "demo", "-o", str(clip), "--force"], check=True,
                       env=with_our_sources(), capture_output=True)
        cache = args.cache or tmp / "warp_cache"  # empty: a fresh machine
        if cache.exists() and any(cache.iterdir()):
            p.error(f"{cache}: not empty, a cold start needs an empty kernel cache")
        cold = one_start(clip, tmp / "cold", cache, device)
        warm = one_start(clip, tmp / "warm", cache, device)
    record = {"card": card, "platform": platform.platform(), "device": device,
              "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "command": "bench_cold_start.py" + (f" --device {args.device}" if args.device else ""),
              "cold": cold, "warm": warm}
    from warpclean.atomic import write_text_atomic

    write_text_atomic(out, json.dumps(record, indent=1) + "\n")
    for name, r in (("cold", cold), ("warm", warm)):
        parts = ", ".join(f"{k} {r['phases_s'].get(k, 0):.1f}" for k in BEFORE_FIRST_ITERATION)
        print(f"{name}: {r['before_first_iteration_s']:.1f} s before the first iteration ({parts}), process "
              f"{r['process_wall_s']:.1f} s; notice: {r['notice'] is not None}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
