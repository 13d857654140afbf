"""Re-cleanup benchmark: keys on a refined clip, re-cleaned warm-started and from scratch, until the checks pass.

    PYTHONPATH=src python benchmarks/bench_reclean.py [--clip demo|CLIP.usda] [--first-minutes 10]
        [--chunk-minutes 0.5] [--max-minutes 10] [--num-envs 4096] [--device cuda:0|cpu] [--out DIR]
    CPU smoke check: --first-minutes 0.05 --chunk-minutes 0.05 --max-minutes 0.1 --num-envs 2 --device cpu

1. `clean` the clip (--first-minutes of training): the previous refinement and its run directory.
2. Keys on it (`default_keys`): the right elbow bent to 70 deg and the right shoulder raised at 40% of the clip, the
   left knee in the middle of its swing nearest 60%; blend window 0.5 s, key weight 3.
3. `reclean` warm-started from step 1's latest checkpoint, and the same re-clean from scratch (same config, same
   reference and reward weights, no initial policy). Each trains in chunks of --chunk-minutes (resuming its own
   run directory) and after each chunk rolls out and runs `reclean_checks`: keyed joints within 5 deg of the keys at
   the keyed frames, MPJPE <= 2 cm to the previous refinement outside the windows, artifact summary not worse.
   Recorded per mode: the training seconds (and wall seconds) until all checks first pass, or None within
   --max-minutes, with the checks after every chunk. The issue's target: warm >= 3x faster than scratch.
   With --check-every-s S instead: one run per mode (`reclean --until-pass`), its playback checked every S seconds
   of training and stopped at the first pass, so the pass time is placed to S without a chunk's restart, and the
   wall time is the re-clean's own, start to written result.
   Both modes in one process: the second finds Newton imported and Warp's kernels loaded (`wall_phases_s`'s
   `imports`), so its wall is the shorter by that; for the wall ratio run one mode per process, one after the other
   (`--modes warm`, then `--modes scratch`), as the figures in benchmarks/RESULTS.md were measured.
JSON in --out (reclean_<device>.json). `--continue` extends that JSON to a larger --max-minutes: each mode resumes its
run directory from the budget its recorded chunks reached, and keeps them.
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
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))

import numpy as np  # noqa: E402
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING

from warpclean.atomic import write_text_atomic  # noqa: E402
from warpclean.keys import keys_from_values  # noqa: E402
from warpclean.train.clean import clean  # noqa: E402
from warpclean.train.config import CleanConfig  # noqa: E402
from warpclean.keys.reclean import RecleanCfg, reclean, warm_start_config  # noqa: E402


def mid_swing_frame(swing, near: int, after: int):
    """The middle frame of the swing (a run of frames with the foot off the ground, [T] bool `swing`) whose middle is
    nearest `near`, among whole swings (not cut by the clip's ends) whose middle lies after `after`; None if none."""
    frames = np.flatnonzero(swing)
    if frames.size == 0:
        return None
    runs = np.split(frames, np.flatnonzero(np.diff(frames) > 1) + 1)
    middles = [int(r[len(r) // 2]) for r in runs if r[0] > 0 and r[-1] < len(swing) - 1]
    middles = [m for m in middles if m > after]
    return min(middles, key=lambda m: (abs(m - near), m)) if middles else None


def default_keys(clip, device: str = "cpu"):
    """The arm keys at 40% of the clip; the left knee in the middle of the left leg's swing nearest 60%, where an
    animator keys a swing knee. Keyed instead at the frame nearest 60% that moved no planted foot, on the 10-s walk
    that was frame 188, the left foot's last stance frame (double support), and the warm re-clean on the CPU held the
    knee 4.5-7.5 deg off its key for 30 minutes, the foot skating where it had to lift early (benchmarks/RESULTS.md).
    A clip without a whole swing of that foot (standing, or the foot never lands) keeps the knee at 60%."""
    from warpclean.analysis.artifacts import analyze

    a, b = int(0.4 * clip.frames), int(0.6 * clip.frames)
    arms = [(None, a, "right_elbow", (70.0,)), (None, a, "right_shoulder", (0.0, 0.0, -40.0))]
    stance = analyze(clip, device=device).stance_by_foot()
    swing = ~np.asarray(stance[(clip.characters[0].name, "left_foot")], bool)
    knee = mid_swing_frame(swing, b, a)
    return keys_from_values(clip, arms + [(None, b if knee is None else knee, "left_knee", (60.0,))])


def null_keys(layer, clip):
    """`layer` with every key's rotation replaced by `clip`'s own at that frame: the blend leaves the keyed frames
    and the frames outside the windows as they were (inside a window it holds the joint near its keyed pose). A warm
    re-clean with them measures what the re-clean's set-up alone does to the previous refinement outside the
    windows (on the 10-s walk, 4.42 cm MPJPE there at iteration 0)."""
    import copy

    from warpclean.keys import keyable_joints

    out = copy.deepcopy(layer)
    by_name = {c.name: c for c in clip.characters}
    for name, joints in out.keys.items():
        motion = by_name[name]
        body = keyable_joints(motion.character)
        for joint, k in joints.items():
            k.rot_b = motion.joint_rot_b[k.frames, body[joint]].copy()
    return out


def load(clip_arg: str):
    if clip_arg == "demo":
        from warpclean.demos.step_reach import make_demo_clip

        return make_demo_clip()
    from warpclean.io.usd_clip import load_clip

    return load_clip(clip_arg)


def reward_overrides(items: list[str] | None) -> list[tuple[str, float]]:
    """--reward NAME=VALUE items as (RewardCfg field, value); SystemExit naming a field RewardCfg lacks."""
    from dataclasses import fields

    from warpclean.env.config import RewardCfg

    names = {f.name for f in fields(RewardCfg)}
    out = []
    for item in items or []:
        name, _, value = item.partition("=")
        if name not in names or not value:
            raise SystemExit(f"bench_reclean.py: --reward {item!r}: give NAME=VALUE with NAME one of {sorted(names)}")
        out.append((name, float(value)))
    return out


def reclean_configs(first_run: Path, warm: bool, args, minutes: float, until_pass: bool = False):
    """(RecleanCfg, CleanConfig) of one re-clean from the bench's arguments, with a budget of `minutes`."""
    rcfg = RecleanCfg(warm_start=warm, key_start_weight=args.key_start_weight, key_action_std=args.key_action_std,
                      action_std=args.action_std, observation_clip=args.observation_clip or None,
                      observe_previous_reference=args.observe == "previous",
                      observe_keys_when_warm=args.observe_keys,
                      key_velocity_feedforward=args.key_feedforward, until_pass=until_pass, pd_base=args.pd_base,
                      start_velocity=args.start_velocity, key_correction_gain=args.key_correction_gain,
                      replay_before_keys=args.replay_before_keys, position_k=args.position_k)
    cfg = warm_start_config(first_run, warm)
    for name, value in reward_overrides(args.reward):  # the re-clean's reward, the previous run's otherwise
        setattr(cfg.env.reward, name, value)
    cfg.max_minutes, cfg.max_iterations, cfg.device = minutes, None, args.device
    cfg.ppo.critic_warmup_iterations = args.critic_warmup
    if args.seed is not None:
        cfg.seed = args.seed
    return rcfg, cfg


def until_pass(refined, layer, first_run: Path, run_dir: Path, warm: bool, args, on_chunk=None,
               earlier: dict | None = None) -> dict:
    """Train in chunks until the checks pass or the budget is spent; the train/wall seconds at the first pass.
    `on_chunk(partial)` is called after every chunk (the bench writes its JSON then: a killed call keeps its chunks).
    `earlier`: this mode's record from a previous call (`--continue`): its chunks are kept and training resumes
    from the run directory's checkpoint at the budget they reached."""
    rcfg = reclean_configs(first_run, warm, args, args.max_minutes)[0]
    chunks, t0 = list((earlier or {}).get("chunks", [])), time.monotonic()
    passed_at = next((c for c in chunks if c["passed"]), None)
    wall0 = chunks[-1]["wall_s"] if chunks else 0.0  # wall seconds keep adding up across calls
    minutes = len(chunks) * args.chunk_minutes
    while minutes < args.max_minutes - 1e-9 and passed_at is None:
        minutes = min(minutes + args.chunk_minutes, args.max_minutes)
        cfg = reclean_configs(first_run, warm, args, minutes)[1]
        res = reclean(refined, layer, first_run, run_dir, rcfg, cfg, quiet=True, resume=bool(chunks))
        c = res.checks
        chunks.append({"train_s": round(res.train_seconds, 2), "wall_s": round(wall0 + time.monotonic() - t0, 2),
                       "iterations": res.iterations, "passed": c.passed, "max_key_error_deg": c.max_key_error_deg,
                       "outside_mpjpe_m": c.outside_mpjpe_m, "outside_root_relative_m": c.outside_root_relative_m,
                       "worse_artifacts": c.worse_artifacts})
        print(f"  {'warm' if warm else 'scratch'} {minutes:.2f} min: " + "; ".join(c.lines()), file=sys.stderr)
        if c.passed:
            passed_at = chunks[-1]
        if on_chunk is not None:
            on_chunk({"passed_train_s": None, "passed_wall_s": None, "chunks": chunks, "partial": True})
    return {"passed_train_s": passed_at and passed_at["train_s"], "passed_wall_s": passed_at and passed_at["wall_s"],
            "chunks": chunks}


def until_pass_single(refined, layer, first_run: Path, run_dir: Path, warm: bool, args) -> dict:
    """One re-clean with `until_pass`, evaluated every --check-every-s: train/wall seconds at the pass and the
    evaluations that led there."""
    rcfg, cfg = reclean_configs(first_run, warm, args, args.max_minutes, until_pass=True)
    cfg.eval_every_s = args.check_every_s
    res = reclean(refined, layer, first_run, run_dir, rcfg, cfg, quiet=True)
    evaluations = json.loads((run_dir / "progress.json").read_text()).get("evaluations", [])
    setup_parts = json.loads((run_dir / "result.json").read_text()).get("setup_parts_s")  # what set-up's wall holds
    at = res.passed_at if res.checks.passed else None
    print(f"  {'warm' if warm else 'scratch'}: " + (f"passed at {at['train_seconds']:.1f} train s" if at else
                                                      "not passed") + "; " + "; ".join(res.checks.lines()),
          file=sys.stderr)
    return {"passed_train_s": at and at["train_seconds"], "passed_wall_s": at and round(res.wall_seconds, 2),
            "passed_iteration": at and at["iteration"], "train_s": round(res.train_seconds, 2),
            "wall_s": round(res.wall_seconds, 2), "wall_phases_s": res.wall_phases_s, "setup_parts_s": setup_parts,
            "iterations": res.iterations,
            "checks": res.checks.to_json(),
            "evaluations": [{k: e.get(k) for k in ("train_seconds", "iteration", "playback_score", "goal_reached",
                                                   "lost_at_step", "max_relaxed_d", "eval_s", "goal_checks")}
                            for e in evaluations]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--clip", default="demo")
    p.add_argument("--first-minutes", type=float, default=10.0)
    p.add_argument("--first-run", type=Path, help="use this finished run directory (its refined.usda, or "
                   "--first-refined) as step 1 instead of training one")
    p.add_argument("--first-refined", type=Path, help="the refined clip of --first-run (default RUN/refined.usda)")
    p.add_argument("--chunk-minutes", type=float, default=0.5)
    p.add_argument("--check-every-s", type=float, help="one run per mode checked every S seconds of training and "
                   "stopped at the first pass (`reclean --until-pass`) instead of chunks")
    p.add_argument("--max-minutes", type=float, default=10.0)
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--device", default="cuda:0" if wp.is_cuda_available() else "cpu")
    p.add_argument("--modes", default="warm,scratch", help="which re-cleans to run, in order (warm, scratch); two "
                   "processes with one mode each run them side by side on one GPU, each with its own JSON")
    p.add_argument("--key-start-weight", type=float, default=RecleanCfg.key_start_weight,
                   help="RSI starts in the lead-up to each key this much likelier (RecleanCfg.key_start_weight)")
    p.add_argument("--observation-clip", type=float, default=RecleanCfg.observation_clip,
                   help="the warm start's clip of the normalised observations, in std (0: none; "
                        "RecleanCfg.observation_clip)")
    p.add_argument("--action-std", type=float, default=RecleanCfg.action_std,
                   help="the warm start's lowest action std on every joint (RecleanCfg.action_std)")
    p.add_argument("--key-action-std", type=float, default=RecleanCfg.key_action_std,
                   help="the warm start's lowest action std on the keyed joints (RecleanCfg.key_action_std)")
    p.add_argument("--observe", choices=("previous", "refined"), default="previous", help="what the observation's "
                   "reference shows: the previous run's reference (RecleanCfg.observe_previous_reference, the "
                   "default; the keys in from scratch or with --observe-keys) or the refined clip with the keys in")
    p.add_argument("--observe-keys", action="store_true", help="a warm re-clean observes the keys too "
                   "(RecleanCfg.observe_keys_when_warm), not the previous reference as it was")
    p.add_argument("--pd-base", choices=("refined", "previous"), default=RecleanCfg.pd_base, help="what the PD "
                   "target's base follows: the previous run's reference with the keys in (the default) or the "
                   "refined clip with the keys in (RecleanCfg.pd_base)")
    p.add_argument("--start-velocity", choices=("refined", "previous"), default=RecleanCfg.start_velocity,
                   help="the velocities resets give: the previous run's reference's with the keys in (the default) "
                   "or the refined clip's (RecleanCfg.start_velocity)")
    p.add_argument("--key-correction-gain", type=float, default=RecleanCfg.key_correction_gain,
                   help="gain of the keyed joints' PD target correction after each playback that held the clip "
                   "(RecleanCfg.key_correction_gain; 0: off)")
    p.add_argument("--replay-before-keys", action=argparse.BooleanOptionalAction,
                   default=RecleanCfg.replay_before_keys, help="go on from the previous playback's state before the "
                   "first key's window (RecleanCfg.replay_before_keys, on by default)")
    p.add_argument("--position-k", type=float, default=RecleanCfg.position_k,
                   help="the re-clean's sharpness of the relaxed position term (RecleanCfg.position_k; default: "
                   "the previous run's k_pos)")
    p.add_argument("--reward", action="append", metavar="NAME=VALUE", help="a RewardCfg field set for the re-cleans "
                   "(warm and scratch alike), e.g. w_foot_slip=0.45; repeatable")
    p.add_argument("--null-keys", action="store_true", help="keys holding the refined clip's own rotations at the "
                   "bench's key frames: what the re-clean's set-up alone does to the clip outside the windows")
    p.add_argument("--key-feedforward", action=argparse.BooleanOptionalAction,
                   default=RecleanCfg.key_velocity_feedforward, help="feed the keys' velocity forward into the PD "
                   "targets (RecleanCfg.key_velocity_feedforward, on by default)")
    p.add_argument("--seed", type=int, help="training seed of the re-cleans (default: the previous run's)")
    p.add_argument("--critic-warmup", type=int, default=0, help="iterations that train the critic alone at the "
                   "start of the warm start (PPOCfg.critic_warmup_iterations)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    p.add_argument("--continue", dest="cont", action="store_true", help="extend the JSON already in --out (same "
                   "--first-run, --chunk-minutes, modes) to a larger --max-minutes, resuming each mode's run")
    args = p.parse_args()
    if args.cont and args.check_every_s is not None:
        p.error("--continue extends chunked runs; --check-every-s runs each mode once")
    if args.cont and not args.first_run:
        p.error("--continue needs --first-run: a step 1 trained again would give another refined clip and other keys")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    work = out / "reclean_runs"
    if args.first_run:  # a run trained elsewhere (e.g. a GPU call's demo run) is step 1
        from warpclean.io.usd_clip import load_clip

        first_dir = args.first_run
        refined = load_clip(args.first_refined or first_dir / "refined.usda")
        progress = json.loads((first_dir / "progress.json").read_text())
        first_info = {"run_dir": str(first_dir), "train_s": progress.get("train_seconds"),
                      "iterations": progress.get("iterations")}
    else:
        clip = load(args.clip)
        cfg = CleanConfig(device=args.device, max_minutes=args.first_minutes, eval_every_s=None)
        cfg.env.num_envs = args.num_envs
        if not args.device.startswith("cuda"):
            cfg.ppo.num_steps_per_env, cfg.ppo.hidden_dims = 4, (64, 64)
        t0 = time.monotonic()
        first_dir = work / "first"
        first = clean(clip, cfg, first_dir, quiet=True)
        refined = first.refined
        first_info = {"train_s": first.train_seconds, "wall_s": time.monotonic() - t0, "iterations": first.iterations}
    layer = default_keys(refined, args.device)
    if args.null_keys:
        layer = null_keys(layer, refined)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if not modes or set(modes) - {"warm", "scratch"}:
        p.error(f"--modes: warm and/or scratch, not {args.modes!r}")
    device = wp.get_device(args.device)
    tag = "cuda" if device.is_cuda else "cpu"
    path = out / (f"reclean_{tag}.json" if modes == ["warm", "scratch"] else f"reclean_{tag}_{'_'.join(modes)}.json")
    # what a --continue must share with the call it extends (missing in older JSON: the defaults of then)
    settings = {"chunk_minutes": None if args.check_every_s else args.chunk_minutes,
                "check_every_s": args.check_every_s, "key_start_weight": args.key_start_weight,
                "critic_warmup": args.critic_warmup, "key_action_std": args.key_action_std,
                "action_std": args.action_std, "observation_clip": args.observation_clip, "observe": args.observe,
                "observe_keys_when_warm": args.observe_keys,
                "seed": args.seed, "key_feedforward": args.key_feedforward, "pd_base": args.pd_base,
                "null_keys": args.null_keys, "start_velocity": args.start_velocity,
                "key_correction_gain": args.key_correction_gain, "replay_before_keys": args.replay_before_keys,
                "position_k": args.position_k, "reward": dict(reward_overrides(args.reward))}
    settings_then = {"chunk_minutes": None, "check_every_s": None, "key_start_weight": 1.0, "critic_warmup": 0,
                     "key_action_std": 0.0, "action_std": 0.0, "observation_clip": None, "observe": "refined",
                     "observe_keys_when_warm": True,
                     "seed": None, "key_feedforward": False,
                     "pd_base": "refined", "null_keys": False, "start_velocity": "refined",
                     "key_correction_gain": 0.0, "replay_before_keys": False, "position_k": None, "reward": {}}
    result = {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "host": platform.node(),
              "device": getattr(device, "name", str(device)), "clip": refined.name if args.first_run else args.clip,
              "num_envs": args.num_envs,
              "first_clean": first_info, "keys": layer.key_count(), "max_minutes": args.max_minutes, **settings,
              "speedup_train_time": None}

    earlier = {}
    if args.cont and path.exists():
        earlier = json.loads(path.read_text())
        if earlier.get("first_clean", {}).get("run_dir") != first_info.get("run_dir") or \
                any(earlier.get(k, settings_then[k]) != v for k, v in settings.items()):
            p.error(f"--continue: {path} was made with another --first-run, --chunk-minutes, --key-start-weight, "
                    "--critic-warmup or --key-action-std")
        result["date"] = earlier.get("date", result["date"])
        result["continued"] = earlier.get("continued", []) + [datetime.now(timezone.utc).isoformat(timespec="seconds")]

    def write() -> None:  # after every chunk
        write_text_atomic(path, json.dumps(result, indent=1))

    for mode in modes:
        def on_chunk(partial, mode=mode):
            result[mode] = partial
            write()
        if args.check_every_s is not None:
            result[mode] = until_pass_single(refined, layer, first_dir, work / mode, mode == "warm", args)
        else:
            result[mode] = until_pass(refined, layer, first_dir, work / mode, mode == "warm", args, on_chunk,
                                      earlier.get(mode))
        write()
    warm, scratch = result.get("warm"), result.get("scratch")
    if warm and scratch and warm["passed_train_s"] is not None and scratch["passed_train_s"] is not None:
        # a warm start that passes untrained (0 train s) has no train-time ratio; its wall time still counts
        result["speedup_train_time"] = (scratch["passed_train_s"] / warm["passed_train_s"]
                                        if warm["passed_train_s"] > 0 else None)
        result["speedup_wall_time"] = scratch["passed_wall_s"] / warm["passed_wall_s"]
    write()
    print(json.dumps({k: result[k] for k in ("device", "speedup_train_time")}), f"-> {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
