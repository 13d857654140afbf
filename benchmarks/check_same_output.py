"""Same seed, same refined clip: the check a change that should not change behaviour (a refactor) must pass.

Runs fixed CPU cleanups through the command line — the demo clip (fine-tuning its shipped policy), the demo from
random networks, a shared DeepMimic clip imported and cleaned, and one re-clean with a key — and writes every time
sample of each refined clip (root path, root and joint rotations, props) to one .npz per case; `--compare DIR`
runs them again and compares with a saved set sample by sample.

    PYTHONPATH=src python benchmarks/check_same_output.py --save /tmp/same_before      # on the old code
    PYTHONPATH=src python benchmarks/check_same_output.py --compare /tmp/same_before   # on the new code

Exit 0 when every sample is within --tol (default 1e-6), 1 where one is not (the case and the largest difference
named), 2 on bad arguments. The saved files stay out of the project: one case is made from shared motion data.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("WARPCLEAN_DEEPMIMIC_DIR", ROOT.parent / "shared" / "data" / "motions" / "deepmimic"))
TRAIN = ["--device", "cpu", "--num-envs", "8", "--max-iterations", "2", "--seed", "0", "--force", "--quiet"]


def _run(*args: str) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} exited {done.returncode}: {done.stderr.strip()[-2000:]}")


def _cli(*args: str) -> None:
    _run("-m", "warpclean", *args)


def cases(work: Path) -> dict[str, Path]:
    """Run every case in `work`; name -> refined clip."""
    out = {}
    demo = work / "demo.usda"
    _cli("demo", "-o", str(demo), "--force")
    out["demo_shipped"] = work / "demo_shipped.usda"
    _run("scripts/train.py", "--usd", str(demo), "-o", str(out["demo_shipped"]), "--run-dir", str(work / "r1"), *TRAIN)
    out["demo_scratch"] = work / "demo_scratch.usda"
    _cli("clean", "--usd", str(demo), "-o", str(out["demo_scratch"]), "--run-dir", str(work / "r2"), "--from-scratch",
         *TRAIN)
    walk = SHARED / "humanoid3d_walk.txt"
    if walk.is_file():
        clip = work / "walk.usda"
        _cli("import", str(walk), "-o", str(clip), "--end", "60", "--force")
        out["walk_scratch"] = work / "walk_refined.usda"
        _run("scripts/train.py", "--usd", str(clip), "-o", str(out["walk_scratch"]), "--run-dir", str(work / "r3"),
             *TRAIN)
        keys = work / "keys.usda"
        _cli("key", str(out["walk_scratch"]), "-o", str(keys), "--frame", "20", "--joint", "right_elbow=60",
             "--force")
        out["walk_reclean"] = work / "walk_reclean.usda"
        _cli("reclean", str(out["walk_scratch"]), "--keys", str(keys), "--from", str(work / "r3"), "-o",
             str(out["walk_reclean"]), "--run-dir", str(work / "r4"), "--device", "cpu", "--max-iterations", "2",
             "--force", "--quiet")
    else:
        print(f"no shared clip at {walk}: the walk cases are left out", file=sys.stderr)
    return out


def samples(path: Path) -> dict[str, np.ndarray]:
    from warpclean.io.usd_clip import load_clip

    clip = load_clip(path)
    arrays = {}
    for i, m in enumerate(clip.characters):
        arrays[f"c{i}_root_pos"] = m.root_pos_w
        arrays[f"c{i}_root_rot"] = m.root_rot_w
        arrays[f"c{i}_joint_rot"] = m.joint_rot_b
    for i, p in enumerate(clip.props):
        arrays[f"p{i}_pos"] = p.pos_w
    return arrays


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--save", type=Path, help="write the cases' samples to this directory")
    mode.add_argument("--compare", type=Path, help="compare the cases' samples with those saved in this directory")
    p.add_argument("--tol", type=float, default=1e-6, help="largest difference allowed per sample")
    args = p.parse_args(argv)
    if args.compare is not None and not args.compare.is_dir():
        print(f"{args.compare}: no such directory of saved samples", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        refined = cases(Path(tmp))
        failed = 0
        for name, path in refined.items():
            got = samples(path)
            if args.save is not None:
                args.save.mkdir(parents=True, exist_ok=True)
                np.savez(args.save / f"{name}.npz", **got)
                print(f"{name}: saved {sum(a.size for a in got.values())} samples")
                continue
            ref_file = args.compare / f"{name}.npz"
            if not ref_file.is_file():
                print(f"{name}: nothing saved to compare with ({ref_file})")
                failed += 1
                continue
            ref = dict(np.load(ref_file))
            if set(ref) != set(got) or any(ref[k].shape != got[k].shape for k in ref):
                print(f"{name}: different arrays or shapes: {sorted(ref)} vs {sorted(got)}")
                failed += 1
                continue
            worst = max(float(np.max(np.abs(ref[k] - got[k]))) for k in ref)
            ok = worst <= args.tol
            failed += not ok
            print(f"{name}: largest difference {worst:.3g} ({'same' if ok else 'DIFFERENT'})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
