"""Keyframe-guided re-cleanup: blend an animator's keys into a refined clip and clean it again, warm-started.

refined clip + key layer -> blended reference (`keys.blend_keys`; the reward and termination follow it, while the
PD base follows the previous run's reference with the same keys in and a warm start's observation that reference as
the previous policy learnt it: `RecleanCfg.observe_previous_reference`, `observe_keys_when_warm`, `pd_base`),
per-frame reward weights (keyed frames weigh `key_weight`, falling to 1 over the blend window), per-joint pose-error
weights (the keyed joints weigh `key_joint_weight` about their keys) and, optionally, RSI start weights (episodes
start `key_start_weight` times more often in the lead-up to a key) -> `clean` with the previous run's config,
starting from its latest checkpoint (critic, normaliser, optimiser) and the actor that played the refined clip,
playing back the evaluated policy closest to passing the checks -> the re-refined clip, and the checks the issue
measures (`reclean_checks`): keyed joints within 5 deg of their keys at the keyed frames, MPJPE to the previous
refinement outside the blend windows <= 2 cm, artifact summary not worse than the previous refinement's (jitter, a
measure of how much the motion moves, against the keyed reference's where the keys raise it:
`KEYED_MOTION_FIGURES`).
"""

# Over 400 lines: RecleanCfg's fields carry the figures behind their defaults, beside the checks and the one
# re-clean job that reads them.

from __future__ import annotations

import copy
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import write_text_atomic
from ..clip import Clip
from ..errors import InputError, SettingError
from . import (KeyLayer, blend_keys, check_keys, displaced_stance_feet, inside_windows, key_errors_deg, keys_for_clip,
                    key_frame_weight, key_pose_weight, key_start_weight)
from ..train.config import CleanConfig, config_from_json, warp_device

DEFAULT_MAX_MINUTES = 3.0  # a warm start is meant to need a fraction of the 10-minute cleanup (target >= 3x faster)
RUN_PD_BASE = "pd_base.usdc"  # in a re-clean's run directory: the clip its PD base read, the keys in (a plain
# clean's is its reference.usdc)


@dataclass
class RecleanCfg:
    window_s: float = 0.5
    """Width of the blend window around each key, s (raised cosine, 0 at +-window/2): long enough for the physics
    to lead into and out of the keyed pose (a quarter of a walking cycle either side at 0.5 s)."""
    key_weight: float = 3.0
    """Reward multiplier at keyed frames (falling to 1 over the window): the warm-started policy already earns its
    reward elsewhere, so the changed frames need the larger share of the gradient."""
    key_joint_weight: float = 5.0
    """Weight of a keyed joint's pose error at its keys (falling to 1 over the window), against 1 for every other
    joint: the keyed joints then count as much as the rest of the body together would at 1 (the CPU re-cleans with
    the frame weight alone left the keys 15-25 deg off: one keyed joint is a fourteenth of the pose term)."""
    key_start_weight: float = 1.0
    """RSI starts from one window width before each blend window through its end are this much likelier than
    elsewhere (1: uniform). Measured on the CPU (benchmarks/RESULTS.md): no better than uniform within 4 minutes;
    at 3 and 6 the warm re-clean passes one 2-minute chunk sooner (950 s against 1070 s, one seed; at 6 the rest of
    the clip is lost for the first chunk). Off by default until a GPU run says more."""
    key_action_std: float = 0.0
    """At a warm start, the action std of the keyed joints' residual coordinates is raised to at least this (in
    units of residual_scale, as `PPOCfg.init_std`; 0: keep the previous policy's). The previous run's policy has
    narrowed its std to 0.19-0.37 (the shipped demo policy, mean 0.29, against 1.0 fresh): it explores the keyed
    joints, the ones the keys move, at a third of a fresh policy's noise. Measured on the CPU (benchmarks/RESULTS.md):
    no clear gain (0.6 passed at 594 and 714 s in two runs, 0 at 714 s, 1.0 at 832 s), so 0 (off)."""
    action_std: float = 0.0
    """At a warm start, the action std of every joint's residual coordinates is raised to at least this (units as
    `key_action_std`; 0: keep the previous policy's). PPO's KL goes with 1/std^2 (`PPOCfg.init_std`), so the
    narrowed std of a trained policy (the 20-s walk's: 0.23-0.50) holds the KL-adaptive learning rate at a fraction
    of a fresh policy's, on the joints that must balance the body around a key as well as on the keyed ones. The
    deterministic playbacks (the checks and the result) use the mean and do not change."""
    observation_clip: float | None = 3.0
    """At a warm start, every normalised observation of the previous policy and critic is clipped to +-this many of
    its normaliser's std (`PPOCfg.observation_clip`; None: not clipped). The previous run's normaliser knows only its
    clip: on a repetitive one (a walk) a key takes inputs 12-22 std outside it, where the network extrapolates. The
    20-s walk's warm re-clean fell 7 frames after the arm key at every check for 73 H100 s and 308 CPU s
    (its action std raised to 1.0 on every joint: the same), while from scratch it passed at 81 H100 s; with the
    inputs clipped to 3 the previous policy, untrained, played the keyed walk whole (to 5: lost 21 frames later).
    Its own playback outside the keys stays within 3 std but for a few inputs (the walk's at most 4.6)."""
    observe_previous_reference: bool = True
    """Show the policy, as the observation's future reference frames, the previous run's reference (the clip it
    learnt to observe, its `reference.usdc`; the keys in from scratch or with `observe_keys_when_warm`), while the
    reward and termination follow the refined clip with the keys in (the PD base: `pd_base`). The previous policy
    plays its own reference back exactly but, shown the refined clip, loses the whole demo (73 cm MPJPE at iteration
    0, benchmarks/RESULTS.md): the warm start then relearns everything, not only the keyed windows. False, or a run
    without its reference: observe the refined clip with the keys in."""
    observe_keys_when_warm: bool = False
    """At a warm start, show the keys in the observation's future reference frames (True) or the
    previous reference as the previous policy learnt it (False): the keys then reach the body through the PD base
    (`pd_base`, keyed either way), their velocity fed forward (`key_velocity_feedforward`) and the reward, and the
    policy's inputs are the ones it was trained on. Shown the keys, the previous policy reads inputs it never saw
    and answers with its whole body: untrained, with the bench's keys, it missed the checks on all three bench
    clips (the 20-s walk's planted foot dragged on 9 stance frames in the arm's window, 2.39 cm outside the windows;
    the demo's keys 5.95 deg off and its feet sliding; the 10-s walk's keys 6.31 deg off), and not shown them it
    met every check on all three (benchmarks/RESULTS.md, CPU). A fresh policy (from scratch) observes the keys: it
    learns on them from its first step (not measured the other way)."""
    key_velocity_feedforward: bool = True
    """Feed the keys' velocity forward into the PD targets (`reference.edit_feedforward`): the drive servos the
    edit's velocity instead of damping it, so the keyed joints can turn as fast as the keys ask. The bench's keys
    turn the shoulder 89 deg within a quarter second; the damped drive moves it at most effort / kd = 2.5 rad/s.
    Measured on the CPU demo (benchmarks/RESULTS.md): the previous policy untrained reaches the keys within 8.8 / 6.7 /
    4.5 deg instead of 11.7 / 29.5 / 16.0, and the warm re-clean passed at 234 iterations against 726 without it
    (both observing the previous reference) and 992 observing the refined clip. False: the drive as trained."""
    pd_base: str = "previous"
    """What the PD target's base, SLERP(q_t, q_base_t+1, alpha) + residual, reads: "previous", the previous run's
    reference with the keys in (the clip the observation shows, `observe_previous_reference`; a run without its
    reference falls back to "refined"), or "refined", the refined clip with the keys in (the clip the reward and
    termination follow). The previous policy was trained with its reference as the base: outside the
    windows it then plays its refinement back as it did. With the refined clip as the base it plays away from it
    before any key: keys that hold the clip's own rotations leave the demo 8.25 cm off outside the windows at
    iteration 0 (0.16 cm with "previous"), the 10-s walk 4.42 cm (benchmarks/RESULTS.md). Measured with the bench's
    keys: the demo's warm re-clean passes at 123-169 train s on three CPU seeds against 169-231 s, and
    at 101.9 against 111.2 s on an H100; on the 10-s walk, after 144 train s on the H100, 2.05 against 3.11 cm
    outside the windows (neither passed). This base measured worse (12.8 against 3.9 cm at iteration 0)
    before the observation showed the previous reference and the keys' velocity was fed forward."""
    start_velocity: str = "previous"
    """What velocities resets (RSI and the playback's start) give the character, the pose always the refined clip's
    with the keys in: "previous", the previous run's reference with the keys in (needs the run's reference, else
    "refined"), or "refined", the refined clip's. The previous run started its playback at its
    reference's frame 0; the refined clip has that frame's pose but not its velocities (the 10-s walk: 0.17 m/s apart
    on average over the bodies), and the previous policy, started with the refined clip's, walks 1.65 cm away from
    its own refinement before the first key (0.001 cm started with its reference's; keys holding the clip's own
    rotations, PD base "previous", iteration 0, benchmarks/RESULTS.md)."""
    replay_before_keys: bool = True
    """Play the frames before the first key's blend window as the previous run played them: every playback goes on
    from the previous playback's simulation state at the frame before that window (its `rollout.npz`), and
    training starts no episode before it. Keys cannot change what comes before them; the warm start, trained on,
    does (the demo's CPU re-clean drifted 1.1-2.0 cm from its refinement over frames 15-35, before any key,
    benchmarks/RESULTS.md). Measured on the CPU demo (with the key correction): passed at 77.9 / 108.9 train s on
    two seeds against 276.4 / 216.7 s from frame 0. RSI then takes weights (0 before that frame), so it does not
    also start at frames whose reference penetrates itself (`StartCfg.resolve_penetrating` settles those for
    uniform starts only; a refined clip seldom has any). False, or a run without the state: every playback from
    frame 0."""
    key_correction_gain: float = 1.0
    """Gain of the keyed joints' PD target correction (`key_correction`): after each evaluation's playback that
    held the whole clip and did not pass, each keyed joint's remaining error at its key, in its coordinates, is
    added times this to the PD target over the key's blend window (iterative learning control; 0: off, the
    policy alone closes the gap). Needs evaluations during training (`CleanConfig.eval_every_s`).
    Measured on the H100 (benchmarks/RESULTS.md), the demo's warm re-clean with the bench's keys passes at 53 / 45 /
    57 train s on three seeds against 75 / 63 / 63 s without (keys 0.17 against 4.5-4.8 deg at the pass), the 10-s
    walk's at 226 against 238 s; on the CPU (32 worlds, two seeds) later, 217 / 276 against 169 / 123 s: the keys
    are met within 45 s there too, and the rest of the clip, which the fully reached keys move more, holds it; with
    `replay_before_keys` as well, 77.9 / 108.9 s."""
    key_correction_max_deg: float = 30.0
    """Bound of each coordinate's correction, deg: a key the body cannot reach (through the torso, past a joint
    limit) must not wind the correction up without end."""
    position_k: float | None = None
    """The re-clean's sharpness of the reward's relaxed position term (`RewardCfg.k_pos`, exp(-k mean d^2); None:
    the previous run's, 10). At 10 a body 2 cm off costs 0.4% of the term and 5 cm 2.5%, where the outside check
    asks for 2 cm: a warm start that has met its keys drifts from the refinement at a few cm with next to no
    gradient to bring it back (benchmarks/RESULTS.md). Measured on the CPU demo's warm re-clean (four
    seeds, checks every 15 s): at 100 it passed at the same check as at 10 on two seeds and one and two checks
    sooner on the others (mean 96 against 107 train s), at 300 on two seeds 107 / 76 s: no clear gain, so off
    until a GPU run says more."""
    warm_start: bool = True
    """Start from the previous run's latest checkpoint (False: from scratch, the benchmark's baseline)."""
    max_key_error_deg: float = 5.0
    """Check: keyed joints at the keyed frames at most this far from their keys."""
    max_outside_mpjpe_m: float = 0.02
    """Check: MPJPE to the previous refinement over the frames outside every blend window."""
    until_pass: bool = False
    """Run all three checks on every evaluation's playback (every `CleanConfig.eval_every_s` of training) and stop
    at the first that passes, playing that policy back: the re-clean takes as long as the fix needs, the budget
    only caps it. (A clip at another fps than the control's is checked on control-step samples during training and
    on physics-step samples at the end, so the final checks can differ slightly.)"""

    def __post_init__(self):
        # each setting with the flag `warpclean reclean` sets it by, if any, for the one line a bad value gets
        for name in ("pd_base", "start_velocity"):
            if getattr(self, name) not in ("previous", "refined"):
                raise SettingError(f"RecleanCfg.{name} must be 'previous' or 'refined', not {getattr(self, name)!r}")
        ranges = {"window_s": ("--window", 0.0, None), "key_weight": ("--key-weight", 1.0, None),
                  "key_joint_weight": (None, 1.0, None),
                  "key_start_weight": (None, 1.0, None),
                  "key_action_std": (None, 0.0, 10.0), "action_std": (None, 0.0, 10.0),
                  # above 2 the correction overshoots by more than the error it fixes
                  "key_correction_gain": (None, 0.0, 2.0),
                  "key_correction_max_deg": (None, 0.0, None)}
        for name, (flag, low, high) in ranges.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= low
                    and (high is None or value <= high)):
                bound = f">= {low:g}" if high is None else f"between {low:g} and {high:g}"
                raise SettingError(f"RecleanCfg.{name}{f' ({flag})' if flag else ''} must be {bound}, not {value!r}")
        if self.observation_clip is not None and not (np.isfinite(self.observation_clip)
                                                      and 0 < self.observation_clip <= 10):
            raise SettingError(f"RecleanCfg.observation_clip must be above 0 and at most 10, "
                               f"or None (0 at the command line), not {self.observation_clip!r}")
        # past 10000 a 1-cm miss pays nothing
        if self.position_k is not None and not (np.isfinite(self.position_k) and 0 < self.position_k <= 10000):
            raise SettingError(f"RecleanCfg.position_k must be above 0 and at most 10000, or None, "
                               f"not {self.position_k!r}")


def load_reclean_settings(path=None, **given) -> RecleanCfg:
    """A RecleanCfg from a TOML file of its fields (`warpclean reclean --config`), type-checked, with the `given`
    fields that are not None over it; its own check refuses values out of range. observation_clip 0 in the file is
    None (not clipped): TOML has no null."""
    import typing

    from ..train.config import check_setting, read_toml

    values = {}
    if path is not None:
        values = read_toml(path, "re-clean config file")
        hints = typing.get_type_hints(RecleanCfg)
        for key, value in values.items():
            check_setting(hints, key, value, str(path))
        if values.get("observation_clip") == 0:
            values["observation_clip"] = None
    values.update({k: v for k, v in given.items() if v is not None})
    return RecleanCfg(**values)


# Artifact summary figures that are better when lower, and how much worse than before still counts as "not worse":
# an absolute slack (the noise of one re-simulation) plus 10% of the previous figure.
WORSE_SLACK = {"self_penetration_max_m": 0.005, "self_penetration_mean_m": 0.001, "self_penetration_frames": 2,
               "inter_penetration_max_m": 0.005, "ground_penetration_mm": 1.0, "floating_mm": 1.0,
               "foot_skate_m_s": 0.02, "foot_skate_ratio": 0.02, "jitter_m_s2": 0.5}
WORSE_RELATIVE = 0.10
# Figures that measure how much the motion moves rather than a fault of it: what the keys themselves add to them is
# the animator's edit (a keyed elbow bent 70 deg within half a second adds acceleration), so their bar is the keyed
# reference's figure where that is higher than the previous refinement's. Contact figures get no such credit: keys
# that drive an arm into the torso are for the physics to fix.
KEYED_MOTION_FIGURES = ("jitter_m_s2",)


@dataclass
class RecleanChecks:
    key_error_deg: dict[str, float]
    max_key_error_deg: float
    outside_frames: int
    outside_mpjpe_m: float | None  # None when every frame lies in some window
    worse_artifacts: dict[str, tuple[float, float]] = field(default_factory=dict)  # metric -> (before, after)
    keys_ok: bool = False
    outside_ok: bool = False
    artifacts_ok: bool = False
    # Reported, not checked: the same frames with each frame's root aligned. On the 10-s walk the warm re-clean's
    # global figure was mostly the root's drift (benchmarks/RESULTS.md), which this one leaves out.
    outside_root_relative_m: float | None = None

    @property
    def passed(self) -> bool:
        return self.keys_ok and self.outside_ok and self.artifacts_ok

    def to_json(self) -> dict:
        return dict(asdict(self), passed=self.passed)

    def lines(self) -> list[str]:
        out = [f"keyed joints: max {self.max_key_error_deg:.2f} deg from their keys "
               f"({'ok' if self.keys_ok else 'NOT within the limit'})"]
        if self.outside_mpjpe_m is None:
            out.append("every frame lies in a blend window: no MPJPE outside the windows")
        else:
            out.append(f"outside the blend windows ({self.outside_frames} frames): MPJPE "
                       f"{100 * self.outside_mpjpe_m:.2f} cm to the previous refinement "
                       f"({'ok' if self.outside_ok else 'NOT within the limit'})"
                       + ("" if self.outside_root_relative_m is None else
                          f"; root-relative {100 * self.outside_root_relative_m:.2f} cm"))
        out.append("artifacts: not worse than the previous refinement" if self.artifacts_ok else
                   "artifacts worse: " + ", ".join(f"{k} {b:.4g} -> {a:.4g}" for k, (b, a) in
                                                   self.worse_artifacts.items()))
        return out


def outside_window_mpjpe(clip: Clip, previous: Clip, outside: np.ndarray) -> tuple[float, float] | None:
    """(global, root-relative) MPJPE (m) of `clip` against `previous` over the frames flagged in `outside` [T], mean
    over characters; None when no frame is flagged. Both from one forward kinematics of each clip."""
    from ..analysis.mpjpe import mpjpe
    from ..kinematics import body_transforms

    if not outside.any():
        return None
    by_name = {c.name: c for c in previous.characters}
    pairs = [(body_transforms(m, "cpu")[0][outside], body_transforms(by_name[m.name], "cpu")[0][outside])
             for m in clip.characters]
    return (float(np.mean([mpjpe(p, q) for p, q in pairs])),
            float(np.mean([mpjpe(p, q, root_relative=True) for p, q in pairs])))


def distance_to_checks(clip: Clip, previous: Clip, layer: KeyLayer, outside: np.ndarray, cfg: RecleanCfg) -> float:
    """How far a playback is from passing the key and MPJPE checks: the larger of (worst key error / its limit)
    and (MPJPE outside the windows / its limit); <= 1 passes both. The re-clean keeps the evaluated policy with the
    smallest one: the plain mean tracking error barely sees one keyed arm over a few frames."""
    keys = max(key_errors_deg(clip, layer).values()) / cfg.max_key_error_deg
    mp = outside_window_mpjpe(clip, previous, outside)
    return max(keys, 0.0 if mp is None else mp[0] / cfg.max_outside_mpjpe_m)


def worse_artifacts(before: dict, after: dict, keyed: dict | None = None) -> dict[str, tuple[float, float]]:
    """Summary figures (see WORSE_SLACK) where `after` exceeds `before` by more than the slack; `keyed`, the keyed
    reference's summary, raises the bar of KEYED_MOTION_FIGURES to its own figure."""
    out = {}
    for key, slack in WORSE_SLACK.items():
        b, a = before.get(key), after.get(key)
        if b is None or a is None:
            continue
        if keyed is not None and key in KEYED_MOTION_FIGURES and keyed.get(key) is not None:
            b = max(b, keyed[key])
        if a > b + slack + WORSE_RELATIVE * abs(b):
            out[key] = (float(b), float(a))
    return out


def reclean_checks(refined: Clip, previous: Clip, layer: KeyLayer, cfg: RecleanCfg, before_summary: dict,
                   after_summary: dict, keyed_summary: dict | None = None) -> RecleanChecks:
    """The issue's measurements of a re-cleanup (`refined`) against the previous refinement and the keys;
    `keyed_summary` (the keyed reference's artifact summary) sets the bar of the motion figures (`worse_artifacts`)."""
    errs = key_errors_deg(refined, layer)
    outside = ~inside_windows(layer, previous, cfg.window_s)
    both = outside_window_mpjpe(refined, previous, outside)
    mp, rr = (None, None) if both is None else both
    worse = worse_artifacts(before_summary, after_summary, keyed_summary)
    worst = max(errs.values())
    return RecleanChecks(errs, worst, int(outside.sum()), mp, worse, keys_ok=worst <= cfg.max_key_error_deg,
                         outside_ok=mp is None or mp <= cfg.max_outside_mpjpe_m, artifacts_ok=not worse,
                         outside_root_relative_m=rr)


def warm_start_config(previous_run: str | Path, warm: bool = True) -> CleanConfig:
    """The previous run's CleanConfig (same network, env and PPO settings), starting from its latest checkpoint
    (critic, normalisers, optimiser) with the actor that played its refined clip (`best_actor.pt`, when the run
    evaluated during training: the latest actor may be another, worse one)."""
    previous_run = Path(previous_run)
    if not (previous_run / "config.json").is_file():
        raise InputError(previous_run, "not a warpclean run directory (no config.json)")
    cfg = config_from_json(previous_run / "config.json")
    checkpoint = previous_run / "checkpoints" / "latest.pt"
    if warm and not checkpoint.is_file():
        raise InputError(previous_run, "run directory has no checkpoints/latest.pt to warm-start from")
    cfg.init_policy = str(checkpoint) if warm else None
    best = previous_run / "best_actor.pt"
    cfg.init_actor = str(best) if warm and best.is_file() else None
    return cfg


def keyed_action_std(layer: KeyLayer, clip: Clip, std: float, every_joint: float = 0.0) -> np.ndarray:
    """Per action dimension [M * (Q + 1)] (each character's Q joint residuals then its alpha, the env's order): `std`
    on the residual coordinates of the joints `layer` keys for that character, `every_joint` on the other joints'
    (0: leave as is); alpha is left as is."""
    from ..env.layout import JointLayout

    layout = JointLayout.from_character(layer.character)
    per_agent = layout.num_coords + 1
    out = np.zeros(len(clip.characters) * per_agent)
    for m in range(len(clip.characters)):
        out[m * per_agent: m * per_agent + layout.num_coords] = max(every_joint, 0.0)
    if std <= 0.0:
        return out
    for m, motion in enumerate(clip.characters):
        for joint in layer.keys.get(motion.name, {}):
            j = layout.names.index(joint)
            start = m * per_agent + int(layout.coord_start[j])
            out[start: start + int(layout.coord_count[j])] = max(std, every_joint)
    return out


def previous_reference(previous_run: Path, refined: Clip, name: str | None = None) -> tuple[Clip | None, str]:
    """The clip the previous run's policy learnt to observe (`clean.RUN_REFERENCE` in its run directory; with
    `name` RUN_PD_BASE, the one a re-clean's PD base read), or None with the reason when it has none or it does not
    match `refined` frame for frame."""
    from ..io.usd_clip import load_clip
    from ..train.clean import RUN_REFERENCE

    name = name or RUN_REFERENCE
    path = previous_run / name
    if not path.is_file():
        return None, f"it has no {name} (a run from before it was kept)"
    try:
        reference = load_clip(path)
    except InputError as err:  # e.g. a run directory moved away from the character asset it points to
        return None, f"its {name} cannot be read ({err})"
    if reference.frame_layout != refined.frame_layout:
        return None, f"its {name} does not match the refined clip's frames, fps and characters"
    return reference, ""


def check_run_matches(previous_run: Path, clip: Clip) -> None:
    """Refuse a run whose policy was trained for another number of characters (its networks would not fit)."""
    roll = previous_run / "rollout.npz"
    if roll.is_file():
        with np.load(roll) as z:
            m = int(z["body_pos_w"].shape[1])
        if m != len(clip.characters):
            raise InputError(previous_run, f"the run's policy is for {m} character(s), the clip has "
                                           f"{len(clip.characters)}")


def first_window_start_s(layer: KeyLayer, window_s: float) -> float:
    """When the first key's blend window opens, s (the blend weight is 0 before it)."""
    return float(layer.keyed_frames()[0]) / layer.fps - 0.5 * window_s


def previous_playback_start(previous_run: Path, refined: Clip, layer: KeyLayer, window_s: float,
                            control_hz: float):
    """(`runner.PlaybackStart` at the control step before the first key's window, from the previous run's playback,
    or None, with the reason when there is none): the previous run's `rollout.npz` must hold its simulation state
    and be `refined`'s playback (same steps, the same bodies before the window)."""
    from ..retime import resampled_frame_count
    from ..kinematics import body_transforms
    from ..train.rollout import PlaybackStart, playback_prefix

    path = previous_run / "rollout.npz"
    if not path.is_file():
        return None, "it has no rollout.npz"
    with np.load(path) as z:
        roll = {k: z[k] for k in z.files}
    if "world_q" not in roll:
        return None, "its rollout.npz has no simulation state (a run from before it was kept)"
    frame = int(np.floor(first_window_start_s(layer, window_s) * control_hz + 1e-9)) - 1
    if frame < 1:
        return None, "the first key's window opens at the clip's start"
    if len(roll["body_pos_w"]) != resampled_frame_count(refined.frames, refined.fps, control_hz) or \
            roll["body_pos_w"].shape[1] != len(refined.characters):
        return None, "its playback does not match the refined clip's frames and characters"
    if abs(refined.fps - control_hz) < 1e-9:  # frame for frame: the playback before the window is the refined clip
        drift = max(float(np.abs(body_transforms(m, "cpu")[0][:frame + 1] - roll["body_pos_w"][:frame + 1, i])
                          .max()) for i, m in enumerate(refined.characters))
        if drift > 0.005:
            return None, f"its playback is {100 * drift:.1f} cm from the refined clip before the first key"
    elif "physics_body_pos_w" not in roll:
        return None, "its playback has no physics-rate record for a clip at another rate than the control's"
    return PlaybackStart(frame, roll["world_q"][frame], roll["world_qd"][frame], playback_prefix(roll, frame)), ""


def no_starts_before(frame_s: float, clip: Clip, weight: np.ndarray | None) -> np.ndarray:
    """RSI weights [T] (`weight`, or 1) with the clip frames before `frame_s` seconds at 0."""
    out = np.ones(clip.frames) if weight is None else np.array(weight, np.float64)
    out[np.arange(clip.frames) / clip.fps < frame_s - 1e-9] = 0.0
    return out


@dataclass
class RecleanResult:
    refined: Clip
    blended: Clip
    run_dir: Path
    checks: RecleanChecks
    before: object  # ArtifactReport of the previous refinement
    after: object  # ArtifactReport of the re-refined clip
    iterations: int
    train_seconds: float
    wall_seconds: float
    passed_at: dict | None = None  # with `until_pass`: the evaluation that passed (train seconds, iteration)
    wall_phases_s: dict = field(default_factory=dict)  # clean's phases and the re-clean's own set-up and checks


def reclean(refined: Clip, layer: KeyLayer, previous_run: str | Path, run_dir: str | Path,
            cfg: RecleanCfg | None = None, clean_cfg: CleanConfig | None = None, quiet: bool = False,
            resume: bool = False) -> RecleanResult:
    """Re-clean `refined` (a previous refinement) with `layer`'s keys, warm-started from `previous_run`.

    clean_cfg: the config to train with (default `warm_start_config(previous_run, cfg.warm_start)`); its budget is
    the caller's to set. Writes `reclean.json` (checks, settings) beside clean's files in `run_dir`.
    """
    import time

    from ..analysis.artifacts import analyze
    from ..env.reference import ReferenceOverrides
    from ..train.clean import RUN_REFERENCE, TrainingHooks, clean, save_run_clip

    cfg = cfg or RecleanCfg()
    previous_run, run_dir = Path(previous_run), Path(run_dir)
    if run_dir.resolve() == previous_run.resolve():
        raise InputError(run_dir, "the re-clean needs its own run directory (it would overwrite the previous run)")
    layer = keys_for_clip(layer, refined)
    check_keys(layer, refined)
    check_run_matches(previous_run, refined)
    clean_cfg = clean_cfg or warm_start_config(previous_run, cfg.warm_start)
    # a fresh policy's normaliser fits its own data: only a warm start clips (and a scratch re-clean of a re-clean
    # does not take the clip its config kept)
    clip = cfg.observation_clip if clean_cfg.init_policy else None
    if cfg.position_k is not None or clean_cfg.ppo.observation_clip != clip:
        clean_cfg = copy.deepcopy(clean_cfg)  # on a copy: the caller's config stays as it gave it
        if cfg.position_k is not None:
            clean_cfg.env.reward.k_pos = cfg.position_k
        clean_cfg.ppo.observation_clip = clip
    t0 = time.monotonic()
    wp_device = warp_device(clean_cfg.device)
    before = analyze(refined, device=wp_device)
    blended = blend_keys(refined, layer, cfg.window_s)
    displaced = displaced_stance_feet(blended, refined, layer, before.stance_by_foot())
    if displaced:  # said even when quiet (that only drops the progress bar): the animator should know
        from ..console import eprint
        for d in displaced:
            eprint(f"warpclean reclean: the keys at frame {d['frame']} move {d['character']}'s {d['foot']}, its "
                   f"stance foot there, {d['lift_m'] * 100:+.1f} cm up and {d['slide_m'] * 100:.1f} cm along the "
                   "ground with the root held: the physics can reach that pose only by moving the whole body, so "
                   "expect the key or the clip around it to give way (key the other leg or the stance to match)")
    weight = key_frame_weight(layer, refined, cfg.window_s, cfg.key_weight)
    pose_weight = key_pose_weight(layer, refined, cfg.window_s, cfg.key_joint_weight)
    start_weight = (None if cfg.key_start_weight == 1.0 else
                    key_start_weight(layer, refined, cfg.window_s, cfg.key_start_weight))
    outside = ~inside_windows(layer, refined, cfg.window_s)
    observed = keyed_base = None
    if cfg.observe_previous_reference:
        base, reason = previous_reference(previous_run, refined)
        if base is not None:
            # the PD base carries the keys of every earlier re-clean too (its own file), the observation what the
            # previous policy learnt on (`observe_keys_when_warm`)
            keyed, why = previous_reference(previous_run, refined, RUN_PD_BASE)
            if keyed is None and (previous_run / RUN_PD_BASE).is_file() and not quiet:
                from ..console import eprint
                eprint(f"warpclean reclean: {previous_run}: {why}; the PD base reads its {RUN_REFERENCE} with the "
                       "new keys in, without the keys of the re-clean that made it")
            keyed_base = blend_keys(base if keyed is None else keyed, layer, cfg.window_s)
            keys_observed = cfg.observe_keys_when_warm or not clean_cfg.init_policy
            observed = keyed_base if keys_observed else base
        elif not quiet:
            from ..console import eprint
            eprint(f"warpclean reclean: {previous_run}: {reason}; the policy observes the refined clip with the keys "
                   "in, and its PD base and start velocities follow it (a warm start then relearns the whole clip)")
    start = None
    if cfg.replay_before_keys:
        start, why = previous_playback_start(previous_run, refined, layer, cfg.window_s,
                                             clean_cfg.env.sim.control_hz)
        if start is None and not quiet:
            from ..console import eprint
            eprint(f"warpclean reclean: {previous_run}: {why}; every playback starts at frame 0")
        if start is not None:
            start_weight = no_starts_before(start.frame / clean_cfg.env.sim.control_hz, refined, start_weight)
    pd_base = keyed_base if cfg.pd_base == "previous" else None
    start_velocity = keyed_base if cfg.start_velocity == "previous" else None
    std_floor = (keyed_action_std(layer, refined, cfg.key_action_std, cfg.action_std) if clean_cfg.init_policy
                 else None)
    correction = None
    if cfg.key_correction_gain > 0:
        from .key_correction import KeyCorrection

        correction = KeyCorrection(layer, blended, cfg.window_s, cfg.key_correction_gain,
                                   np.radians(cfg.key_correction_max_deg))
    passes = None
    if cfg.until_pass:
        before_summary = before.to_json()["summary"]
        keyed_summary = analyze(blended, device=wp_device).to_json()["summary"]  # as clean's own `before` will be

        def passes(clip: Clip) -> dict:  # the checks, kept with each evaluation: which one held a late pass
            after_summary = analyze(clip, device=wp_device).to_json()["summary"]
            return reclean_checks(clip, refined, layer, cfg, before_summary, after_summary, keyed_summary).to_json()
    # what the PD base reads (the keys in), for a re-clean of this one, kept before training as clean keeps the
    # observed reference: a re-clean of a run stopped part-way still finds it
    run_dir.mkdir(parents=True, exist_ok=True)
    save_run_clip(blended if pd_base is None else pd_base, run_dir / RUN_PD_BASE)
    t_clean = time.monotonic()
    overrides = ReferenceOverrides(frame_weight=weight, pose_weight=pose_weight, start_weight=start_weight,
                                   observed=observed,
                                   feedforward_base=refined if cfg.key_velocity_feedforward else None,
                                   pd_base=pd_base, start_velocity=start_velocity)
    hooks = TrainingHooks(playback_score=lambda clip: distance_to_checks(clip, refined, layer, outside, cfg),
                          action_std_floor=std_floor, stop_when=passes, key_correction=correction,
                          playback_start=start)
    result = clean(blended, clean_cfg, run_dir, resume=resume, quiet=quiet, overrides=overrides, hooks=hooks)
    t_checks = time.monotonic()
    out = result.refined
    out.name = refined.name
    out.meta = dict(out.meta, refined_by="warpclean reclean", keys=blended.meta.get("keys"))
    after = result.after
    keyed = result.before.to_json()["summary"]  # clean's analysis of its input, the keyed reference
    checks = reclean_checks(out, refined, layer, cfg, before.to_json()["summary"], after.to_json()["summary"],
                            keyed)
    wall = time.monotonic() - t0
    phases = {"reclean_setup": round(t_clean - t0, 3), **result.wall_phases_s,
              "reclean_checks": round(time.monotonic() - t_checks, 3)}

    def source(c: Clip | None) -> str:  # what the observation, the PD base and the starts followed
        if c is None:
            return "refined with keys"
        return "previous reference with keys" if c is keyed_base else "previous reference"

    summary = {"previous_run": str(previous_run), "keys": layer.source, "key_count": layer.key_count(),
               "observed": source(observed), "pd_base": source(pd_base), "start_velocity": source(start_velocity),
               "settings": asdict(cfg), "warm_start_from": clean_cfg.init_policy, "iterations": result.iterations,
               "train_seconds": result.train_seconds, "wall_seconds": wall, "wall_phases_s": phases,
               "checks": checks.to_json(),
               "keys_moving_the_stance": displaced, "passed_at": result.goal_reached,
               "key_correction": result.key_correction,
               "replayed_until_frame": None if start is None else round(
                   start.frame * refined.fps / clean_cfg.env.sim.control_hz, 3)}
    write_text_atomic(run_dir / "reclean.json", json.dumps(summary, indent=1))
    return RecleanResult(out, blended, run_dir, checks, before, after, result.iterations, result.train_seconds, wall,
                         result.goal_reached, phases)
