#!/usr/bin/env python
"""Ship a policy trained by warpclean for one clip: copy it under assets/policies/ with the clip's fingerprint.

    python scripts/ship_policy.py POLICY.pt --clip CLIP.usda --name demo_step_reach --command "how it was trained" \
        [--result RESULT.json]
    python scripts/ship_policy.py --run RUN_DIR --clip CLIP.usda --name ... --command "..."
        (from a run directory: its best evaluated actor with the last critic, and its result.json)

`warpclean clean` then starts from this policy whenever it is given the very same clip (see train/shipped.py).
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from warpclean.io.usd_clip import load_clip  # noqa: E402
from warpclean.paths import assets_dir  # noqa: E402
from warpclean.train.shipped import clip_fingerprint  # noqa: E402


def write_run_policy(run_dir: Path, dst: Path) -> None:
    """The run's best evaluated actor (what its playback used) with its last critic, as one checkpoint."""
    import torch

    last = torch.load(run_dir / "checkpoints" / "latest.pt", map_location="cpu", weights_only=False)
    best = run_dir / "best_actor.pt"
    actor = torch.load(best, map_location="cpu") if best.is_file() else last["actor_state_dict"]
    torch.save({"actor_state_dict": actor, "critic_state_dict": last["critic_state_dict"], "iter": last["iter"]}, dst)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", nargs="?", help="policy checkpoint (or give --run)")
    ap.add_argument("--run", type=Path, help="run directory: ship its best evaluated actor and its result.json")
    ap.add_argument("--clip", required=True)
    ap.add_argument("--name", required=True)
    ap.add_argument("--command", required=True, help="the command that trained it (recorded)")
    ap.add_argument("--result", help="the run's result.json, whose figures are recorded beside the policy")
    ap.add_argument("--folder", type=Path, help="where to ship it (default: the checkout's assets/policies)")
    args = ap.parse_args(argv)
    folder = args.folder or assets_dir() / "policies"
    folder.mkdir(exist_ok=True)
    if (args.policy is None) == (args.run is None):
        ap.error("give either POLICY.pt or --run RUN_DIR")
    clip = load_clip(args.clip)
    if args.run:
        write_run_policy(args.run, folder / f"{args.name}.pt")
        args.result = args.result or str(args.run / "result.json")
    else:
        shutil.copyfile(args.policy, folder / f"{args.name}.pt")
    info = {"policy": f"{args.name}.pt", "clip": clip.name, "clip_fingerprint": clip_fingerprint(clip),
            "frames": clip.frames, "fps": clip.fps, "trained_with": args.command}
    if args.result:
        res = json.loads(Path(args.result).read_text())
        info["training"] = {k: res.get(k) for k in ("iterations", "train_seconds", "env_steps", "lost_at_frame",
                                                    "max_relaxed_error_m")}
        info["training"]["device"] = res.get("config", {}).get("device")
        # the networks the policy was trained with: a fine-tune must build the same ones, whatever the defaults
        ppo = res.get("config", {}).get("ppo", {})
        info["ppo"] = {k: ppo[k] for k in ("hidden_dims", "activation") if k in ppo}
        # and what its outputs mean: the same numbers under another residual scale would be another motion
        action = res.get("config", {}).get("env", {}).get("action", {})
        info["action"] = {k: action[k] for k in ("residual_scale", "pd_base", "velocity_feedforward") if k in action}
    (folder / f"{args.name}.json").write_text(json.dumps(info, indent=1) + "\n")
    print(f"shipped {folder / (args.name + '.pt')} for clip {clip.name} ({info['clip_fingerprint']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
