"""`warpclean.clean`: the whole cleanup job for one clip.

analyse the clip -> build the reference and the Newton env -> train PPO (rsl-rl) within the budget ->
roll the policy out from frame 0 -> the refined clip (what the simulator did) -> analyse it, before/after table.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..atomic import write_text_atomic
from ..clip import Clip
from ..errors import InputError
from .config import CleanConfig, check_values, config_to_dict, warp_device
from .reference_passes import reference_clip
from ..console import eprint
from ..kernel_cache import first_run_notice, preload_kernels
from .rollout import first_lost_frame, refined_clip_from_rollout, rollout, save_rollout
from .runner import train_policy

if TYPE_CHECKING:
    from ..env.reference import ReferenceOverrides

MIN_SECONDS = 1.0  # shorter clips give too few frames to learn a tracking policy from


@dataclass
class CleanResult:
    refined: Clip
    run_dir: Path
    before: object  # ArtifactReport of the input
    after: object  # ArtifactReport of the refined clip
    iterations: int
    train_seconds: float
    lost_at_frame: int | None
    max_relaxed_error_m: float
    preview: bool  # True when the budget was too small to call the result a cleanup
    props_vs_input: list = field(default_factory=list)  # analysis.props.compare_props rows
    goal_reached: dict | None = None  # with `stop_when`: the evaluation that met it (train seconds, iteration)
    key_correction: dict | None = None  # with `key_correction`: the corrections the final playback had (deg)
    wall_phases_s: dict = field(default_factory=dict)  # where the wall time went (`clean`'s summary)


def check_trainable(clip: Clip) -> None:
    clip.validate()
    if clip.duration < MIN_SECONDS:
        raise InputError(clip.source, f"clip is {clip.duration:.2f} s long; at least {MIN_SECONDS:g} s is needed "
                                      "to train on")


def clip_signature(clip: Clip) -> dict:
    """What a run's policy and reference depend on: frames, fps, characters with their bodies, props. A resumed run
    must see the same (another clip gives networks of another size, or trains one policy on two clips)."""
    return {"name": clip.name, "frames": int(clip.frames), "fps": float(clip.fps),
            "characters": [[m.name, list(m.character.body_names)] for m in clip.characters],
            "props": [p.name for p in clip.props]}


def check_resume_signature(clip: Clip, run_dir: Path, resume: bool) -> None:
    """Refuse to resume `run_dir` with a clip other than its own (InputError naming the run); record the clip's
    signature when the run starts. Runs from before the signature existed are not checked."""
    path = run_dir / "clip_signature.json"
    signature = clip_signature(clip)
    if resume and path.is_file():
        old = json.loads(path.read_text())
        if old != signature:
            def says(s):
                props = f", props {', '.join(s['props'])}" if s["props"] else ""
                return (f"{s['name']!r} ({s['frames']} frames at {s['fps']:g} fps, "
                        f"{len(s['characters'])} character(s){props})")
            raise InputError(run_dir, f"this run was trained on {says(old)}, not on {says(signature)}: resume it "
                                      "with its own clip")
        return
    write_text_atomic(path, json.dumps(signature, indent=1))


RUN_REFERENCE = "reference.usdc"  # in a run directory: the reference its policy learnt to observe


def save_run_clip(clip: Clip, path: Path) -> None:
    """A clip kept in a run directory (overwritten): it carries its character, so the run directory can be copied
    or moved on its own."""
    from ..io.usd_clip import save_clip

    save_clip(clip, path, force=True)


def save_run_reference(observed: Clip, run_dir: Path) -> None:
    """Keep the reference the policy observes (the input, pops bridged, or a re-clean's `observed_clip`) in the run
    directory: a later warm re-clean shows the policy this (`reclean`), re-clean after re-clean."""
    save_run_clip(observed, run_dir / RUN_REFERENCE)


@dataclass
class TrainingHooks:
    """What a caller (the re-clean) adds to `clean`'s training and playback, each None for none."""

    playback_score: Callable | None = None
    """(refined clip of an evaluation's playback) -> error, lower is better, that picks the evaluated policy to
    play back (`train_policy`); None: the mean relaxed joint error."""
    action_std_floor: np.ndarray | None = None
    """Lowest action std per action dimension [M * (Q + 1)] (0: leave) for a policy that starts from
    `config.init_policy` (the keyed joints of a warm re-clean); not applied when resuming a run."""
    stop_when: Callable | None = None
    """(refined clip of an evaluation's playback) -> bool, or a mapping with "passed" (kept with the evaluation):
    training ends at the first evaluation that meets it, and its policy is played back (`reclean --until-pass`)."""
    key_correction: object | None = None
    """A `KeyCorrection` (`reclean`): every evaluation's playback that held the whole clip and did not meet
    `stop_when` corrects the keyed joints' PD targets by their remaining error at the keys (`keys.key_correction`);
    the final playback has the corrections the evaluation it plays back had."""
    playback_start: object | None = None
    """A `rollout.PlaybackStart`: every playback (evaluations and the final one) goes on from an earlier playback's
    state at its frame, keeping that playback's record before it (`reclean`: the previous run's, from the frame
    before the first key's window)."""


def clean(clip: Clip, config: CleanConfig | None = None, run_dir: str | Path = "runs/clean", resume: bool = False,
          quiet: bool = False, preview: bool = False, profile: bool = False,
          overrides: ReferenceOverrides | None = None, hooks: TrainingHooks | None = None) -> CleanResult:
    """Clean `clip` under physics; returns the refined clip (input fps and frame count) and both analyses.

    overrides: what the reference takes from other clips or weights than `clip` (`env.reference.ReferenceOverrides`:
    a re-clean's keyed frames and joints, the clip its policy observes, its PD base, its start velocities).
    hooks: what training and playback add (`TrainingHooks`: a re-clean's ranking of evaluations, its stop, its key
    correction, where its playbacks start).
    """
    t_imports = time.monotonic()  # the first clean of a process imports Newton, mujoco-warp and the env here
    import warp as wp

    from ..analysis.artifacts import analyze
    from ..analysis.props import compare_props
    from ..env.reference import ReferenceOverrides, reference_for
    from ..env.tracking_env import TrackingEnv

    imports_s = time.monotonic() - t_imports
    overrides = overrides or ReferenceOverrides()
    hooks = hooks or TrainingHooks()
    playback_score, action_std_floor, stop_when = hooks.playback_score, hooks.action_std_floor, hooks.stop_when
    key_correction, playback_start = hooks.key_correction, hooks.playback_start
    observed_clip = overrides.observed

    cfg = config or CleanConfig()
    check_trainable(clip)
    check_values(cfg)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    check_resume_signature(clip, run_dir, resume)
    wp_device = warp_device(cfg.device)
    if notice := first_run_notice(wp_device):  # also when quiet: the wait it explains is not a progress bar's
        eprint(notice)
        preload_kernels(wp_device)  # the known modules compiled side by side, not one by one at first launch
    t0 = time.monotonic()
    before = analyze(clip, device=wp_device)
    analyze_s = time.monotonic() - t0
    target, passes = reference_clip(clip, before, cfg, wp_device, quiet)
    save_run_reference(target if observed_clip is None else observed_clip, run_dir)
    reference = reference_for(target, cfg.env, wp_device, overrides, analysis=before if target is clip else None)
    if not quiet:
        eprint(f"reference: {reference.frames} control frames at {reference.fps:g} Hz, "
               f"{reference.start_frames.numel()} start frames for RSI, max rho {reference.rho_host.max():.3f} m")
    keys_on_device = None
    if key_correction is not None:  # before the env: its step may capture the offset array in a CUDA graph
        from ..keys.key_correction import KeyCorrectionOnDevice

        keys_on_device = KeyCorrectionOnDevice(key_correction, reference, run_dir, resume)
    t_env = time.monotonic()
    env = TrackingEnv(reference, cfg.env, device=wp_device, seed=cfg.seed)
    cold_start_s = time.monotonic() - t0
    # the set-up's parts: the input's analysis, the reference (repair, FK, rho), the env's own (TrackingEnv.build_s)
    setup_parts = {"analyze": round(analyze_s, 3), "reference": round(t_env - t0 - analyze_s, 3),
                   **{f"env_{k}": v for k, v in env.build_s.items()}}
    if not quiet:
        settled = env.start_frames.numel() - reference.start_frames.numel()  # StartCfg.resolve_penetrating
        eprint(f"env: {cfg.env.num_envs} worlds on {wp.get_device(wp_device)} ready in {cold_start_s:.1f} s"
               + (f", RSI also from {settled} penetrating frames, settled first" if settled else ""))
    if playback_score is not None:  # rollout -> error that ranks the evaluated policies, or None
        def score(roll):
            return playback_score(refined_clip_from_rollout(clip, roll, reference.fps))
    else:
        score = tracking_and_prop_error(target, reference.fps) if clip.props else None
    threshold = cfg.env.termination.threshold
    stop = None
    if stop_when is not None or keys_on_device is not None:
        def stop(roll):
            played = refined_clip_from_rollout(clip, roll, reference.fps)
            verdict = False if stop_when is None else stop_when(played)
            passed = verdict.get("passed") if isinstance(verdict, Mapping) else verdict
            if keys_on_device is not None:  # learns from a playback that held the clip, unless it is the result
                held = roll["lost_at_step"] is None  # train_policy's evaluation found it
                keys_on_device.after_playback(roll["evaluation"], played if held and not passed else None)
            return verdict
    best_playback = {}  # the best evaluation's rollout, if one of this call's: what the final playback would replay
    runner, progress = train_policy(env, cfg, run_dir, resume=resume, quiet=quiet, playback_score=score,
                                    action_std_floor=action_std_floor, stop_when=stop,
                                    playback_start=playback_start,
                                    on_best_playback=lambda roll: best_playback.update(roll=roll))
    t_final = time.monotonic()
    policy = runner.get_inference_policy(device=env.device)
    corrections = None
    if keys_on_device is not None:  # the best evaluated policy is played back, with the corrections it had
        corrections = keys_on_device.play_as(progress.get("evaluations", []), progress.get("best_evaluation"))
    if profile or cfg.profile:
        from .profile import profile_env_step, profile_table

        eprint(profile_table(profile_env_step(env, policy, run_dir)))
    # a clip at another rate than the control's is sampled from the physics steps: every frame a simulated state
    physics_rate = abs(clip.fps - reference.fps) > 1e-9
    if "roll" in best_playback and not physics_rate:
        # the best evaluation's playback is the policy the final one plays (best_actor.pt, with that evaluation's
        # key corrections), deterministically on the same one-world copy: keep it instead of playing it again
        roll = best_playback["roll"]
        save_rollout(roll, run_dir)
    else:  # its evaluation was a resumed run's earlier call, there were none, or frames come at the physics rate
        roll = rollout(env.playback_env(), policy, run_dir, physics_rate=physics_rate, start=playback_start)
    refined = refined_clip_from_rollout(clip, roll, reference.fps)
    refined.name = f"{clip.name}_refined"
    refined.meta = dict(refined.meta, preview=preview, iterations=progress["iterations"],
                        train_seconds=round(progress["train_seconds"], 2))
    after = analyze(refined, device=wp_device)
    props = compare_props(after.props, before.props, refined.props, clip.props) if clip.props else []
    lost = first_lost_frame(roll, threshold, reference.fps, clip.fps)
    # training and evaluations are the run's (a resumed run's earlier calls included), set-up and final this call's
    # other: train_policy's logging, checkpoints and best-actor saves (this call's)
    phases = {"imports": round(imports_s, 3), "setup": round(cold_start_s, 3),
              "runner_setup": progress.get("runner_setup_s", 0.0), "training": round(progress["train_seconds"], 3),
              "evaluations": progress.get("evaluation_wall_s", 0.0), "final": round(time.monotonic() - t_final, 3),
              "other": progress.get("call_overhead_s", 0.0)}
    summary = {"clip": clip.source or clip.name, "iterations": progress["iterations"],
               "train_seconds": progress["train_seconds"], "env_steps": progress["env_steps"],
               "cold_start_s": cold_start_s, "wall_seconds": time.monotonic() - t_imports, "wall_phases_s": phases,
               "setup_parts_s": setup_parts,
               "lost_at_frame": lost,
               "first_full_play_train_s": progress.get("first_full_play_s"),
               "goal_reached": progress.get("goal_reached"),
               "evaluations": progress.get("evaluations", []),
               "max_relaxed_error_m": float(np.max(roll["max_relaxed_d"])), "preview": preview,
               "before": before.to_json()["summary"], "after": after.to_json()["summary"],
               "props_vs_input": props, **passes,
               "key_correction": corrections,
               "config": config_to_dict(cfg)}
    write_text_atomic(run_dir / "result.json", json.dumps(summary, indent=1))
    return CleanResult(refined, run_dir, before, after, progress["iterations"], progress["train_seconds"], lost,
                       summary["max_relaxed_error_m"], preview, props, progress.get("goal_reached"), corrections,
                       phases)


def tracking_and_prop_error(clip: Clip, control_hz: float):
    """Rollout -> error (m) for a clip with props, to rank the evaluated policies: the mean relaxed joint error plus,
    per prop, its mean distance to its recorded trajectory and the horizontal distance of its touchdown to the
    recorded one (where the record lands). Ranked by joint tracking alone, a kick's fine-tune played back its
    starting policy over later ones that sent the ball closer to the record (benchmarks/RESULTS.md): the ball is what
    the clip is about. The mean over the flight alone let a ball 3 cm from its record on average land 24 cm from its
    mark, and where it lands is issue 6's figure."""
    from ..analysis.props import landing_error, prop_trajectory_error

    recorded = {p.name: p for p in clip.props}

    def score(roll: dict) -> float:
        refined = refined_clip_from_rollout(clip, roll, control_hz)
        props = [prop_trajectory_error(p, recorded[p.name])["mean_m"] + landing_error(p, recorded[p.name], clip.fps)
                 for p in refined.props if p.name in recorded]
        return float(np.mean(roll["max_relaxed_d"])) + (float(np.mean(props)) if props else 0.0)

    return score


def before_after_table(before, after) -> str:
    """The artifact summary of both analyses side by side, with the change in %."""
    b, a = before.to_json()["summary"], after.to_json()["summary"]
    rows = [("metric", "before", "after", "change")]
    for key in b:
        vb, va = b[key], a[key]
        if vb is None or va is None:
            continue
        change = "" if abs(vb) < 1e-12 else _change_text(vb, va)
        rows.append((key, f"{vb:.4g}", f"{va:.4g}", change))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    return "\n".join("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
                     for r in rows)


def _change_text(before: float, after: float) -> str:
    """The change in %, or as a factor past 10x (0.0073 -> 2.18 mm reads "299x", not "+29763%")."""
    if before > 0 and after > 10.0 * before:
        return f"{after / before:.0f}x"
    return f"{100.0 * (after - before) / abs(before):+.0f}%"


def props_table(rows: list[dict]) -> str:
    """One line per prop of `compare_props`: the refined prop against the input's."""
    from ..analysis.props import comparison_text

    return "\n".join(f"prop {r['name']} vs input: {comparison_text(r)}" for r in rows)
