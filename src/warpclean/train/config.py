"""Configuration of a cleanup run: the env's dataclasses plus PPO and the budget. TOML overrides, field by field."""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

from ..env.config import TrackingEnvCfg
from ..errors import InputError
from ..edit.separate import SeparationCfg


@dataclass
class PPOCfg:
    num_steps_per_env: int = 24
    """Rollout length per iteration: short rollouts over many worlds (GPU trackers use 16–32)."""
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    learning_rate: float = 1e-3
    """Start of the adaptive schedule (rsl-rl's and BeyondMimic's)."""
    finetune_learning_rate: float = 1e-5
    """Where a fine-tune of a policy file without optimiser state (a shipped policy) starts its adaptive schedule:
    rsl-rl's floor, from which the schedule raises it by 1.5x per minibatch while the KL stays small. Starting at
    learning_rate instead, a fresh Adam moves every weight by ~1e-3 in its first steps: measured on the CPU
    fine-tune of the GPU-trained demo policy, the playback that held the whole clip lost it at step 39-74 for the
    first two minutes (benchmarks/RESULTS.md)."""
    critic_warmup_iterations: int = 0
    """Iterations at the start of a warm start (init_policy, not a resume) that train the critic alone, the actor
    frozen, at `learning_rate`: a re-clean changes the reward (keyed frames and joints weigh more), and the previous
    run's critic then gives advantages that push a policy which already plays most of the clip off it (the H200
    re-clean's first 30 s lost 37 cm on the frames outside the keys). Measured on the CPU re-clean (20 iterations,
    benchmarks/RESULTS.md): no faster, and the first chunk's loss stayed, so 0 (off) by default.
    rsl-rl's PPO only (one character or shared_policy); MAPPO ignores it."""
    schedule: str = "adaptive"
    """rsl-rl's KL-adaptive learning rate (targets desired_kl): robust across clips without per-clip tuning."""
    desired_kl: float = 0.01
    gamma: float = 0.95
    """DeepMimic's discount: tracking rewards are dense, a short horizon (about 0.6 s at 30 Hz) is enough."""
    lam: float = 0.95
    clip_param: float = 0.2
    entropy_coef: float = 0.005
    """A small entropy bonus keeps the learnt std from collapsing early (the value of a published rsl-rl motion
    tracker, BeyondMimic)."""
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    init_std: float = 1.0
    """Initial action std, in units of residual_scale (0.1 rad): about 5.7 deg of residual noise, learnt from there.
    Measured (CPU, demo clip, benchmarks/bench_ppo_kl.py): at std 0.5 one PPO update at lr 1e-5 moves the policy by
    a KL of 0.03 (1.0: 0.003; the KL goes with 1/std^2), so the adaptive schedule peaks at 7.6e-5 within an
    iteration instead of 1.7e-4. rsl-rl's and BeyondMimic's default is 1.0 too."""
    observation_clip: float | None = None
    """Clip every normalised observation of the actor and the critic to +-this many of its normaliser's std (None:
    off). A re-clean's warm start sets it (`RecleanCfg.observation_clip`): a policy trained on a repetitive clip has
    narrow normaliser statistics, and a key takes some of its inputs far outside them. Measured on the 20-s walk
    (benchmarks/RESULTS.md): the arm key's reference velocities 12-22 std out, the network's extrapolation there
    topples the walk 7 frames after the key, and the warm re-clean was still there after 73 H100 s, when the re-clean
    from scratch had passed. Clipped to 3, the same policy, untrained, plays the keyed walk whole. The run's config
    keeps it, so its playbacks, a resume and a later warm start clip too."""
    hidden_dims: tuple[int, ...] = (512, 256, 128)
    """Policy and value MLPs (BeyondMimic's). DeepMimic's 1024-512 ReLU learnt slower on the CPU comparison
    (benchmarks/RESULTS.md) and its update takes a third of an H100 iteration."""
    activation: str = "elu"


@dataclass
class CleanConfig:
    env: TrackingEnvCfg = field(default_factory=TrackingEnvCfg)
    ppo: PPOCfg = field(default_factory=PPOCfg)
    max_iterations: int | None = None
    """Stop after this many PPO iterations (None: no iteration limit)."""
    max_minutes: float | None = 10.0
    """Stop after this much training wall time (the issue's budget per clip on one H100)."""
    seed: int = 0
    device: str = "cuda:0"
    checkpoint_every_s: float = 60.0
    """Write a resumable checkpoint at least this often (and at the end)."""
    eval_every_s: float | None = 30.0
    """Play the clip deterministically from frame 0 this often during training, to record when the policy first
    plays the whole clip without losing tracking (None: only at the end). Costs one clip length of env steps."""
    repair_pops: bool = True
    """Bridge the clip's pops (capture glitches, `analysis.pops`) in the reference before training: a frame a body
    jumps 25+ cm off and back ends every episode that reaches it, and the cleanup never gets past it. The before
    table still measures the input as it is."""
    smooth_reference_s: float = 0.0
    """Low-pass the reference's root path and joint rotations over time by a Gaussian of this full width at half
    maximum before training (`warpclean.edit.smoothing`): a capture's joint jitter then does not reach the PD targets.
    0: off (the default, the paper's; `benchmarks/configs/ppo_smooth_reference.toml`). The before table still
    measures the input, s."""
    align_ground: bool = False
    """Take a floating or sunken root (a misestimated ground plane) out of the reference before training
    (`warpclean.edit.ground_align`): the clip's contacts put back on the ground, so the character need not bend or
    stretch its legs after a root it cannot follow. Off by default and not the paper's
    (`benchmarks/configs/ppo_ground_align.toml`); the before table still measures the input."""
    depenetrate_arms: bool = False
    """Turn each arm out of the body at its shoulder where the reference has it inside (`warpclean.edit.depenetrate`)
    before training, so the character tracks the capture's arm on the body's surface instead of its error pressed
    against the body. Off by default and not the paper's (`benchmarks/configs/ppo_depenetrate.toml`); the before table
    still measures the input."""
    hold_stance_feet: bool = False
    """Take out of the reference's root the drift that makes its planted feet slide (`warpclean.edit.stance_hold`)
    before training, so the character walks the captured steps instead of shuffling after a drifting root. Off by
    default and not the paper's (`benchmarks/configs/ppo_stance_hold.toml`); the before table still measures the
    input."""
    lock_feet: bool = False
    """Hold each planted foot's contact point still in the reference (`warpclean.edit.foot_lock`, two-bone leg IK),
    after the stance hold has taken out the drift all planted feet share: a reference foot that wanders within its
    stance makes the simulated one lift and shuffle. Off by default and not the paper's
    (`benchmarks/configs/ppo_passes_lock.toml`); the before table still measures the input."""
    separation: SeparationCfg = field(default_factory=SeparationCfg)
    """With several characters: move them apart sideways before training where the capture put them through each
    other (`warpclean.edit.separate`; off by default)."""
    profile: bool = False
    """Time the phases and kernels of one env step after training; write profile.json in the run directory."""
    shared_policy: bool = False
    """With several characters: one policy for all of them (PPO on the joint state and action, the paper's
    baseline) instead of MAPPO's policy per character and central critic."""
    init_policy: str | None = None
    """A policy checkpoint to start from (fine-tuning, e.g. the shipped demo policy)."""
    init_actor: str | None = None
    """Actor weights (with normaliser) that replace init_policy's actor: a run's best evaluated actor
    (`best_actor.pt`), the one that played its refined clip, where init_policy is the run's latest checkpoint
    (critic, optimiser). A re-clean must start from the policy that made the clip the animator keyed."""


def _matches(value, hint) -> bool:
    """Whether a TOML / JSON value fits a field's type hint (an int fits a float; a bool is no number)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, h) for h in args)
    if hint is type(None):
        return value is None
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_matches(v, args[0]) for v in value)
        return len(value) == len(args) and all(_matches(v, h) for v, h in zip(value, args))
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True  # an annotation kind not used here: left to the code that reads it


def _type_text(hint) -> str:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return " or ".join(_type_text(h) for h in typing.get_args(hint))
    if hint is type(None):
        return "none"
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list, each {_type_text(args[0])}"
        return f"a list of {len(args)}, each {_type_text(args[0])}"
    return {float: "a number", int: "a whole number", bool: "true or false", str: "a string"}.get(
        hint, getattr(hint, "__name__", str(hint)))


def check_values(cfg: CleanConfig) -> None:
    """InputError, in one line, for a setting of the right type whose value no run can use (what the type check of
    a config file cannot see); every job that trains on a CleanConfig calls it first."""
    offsets = cfg.env.obs.future_offsets
    if not offsets or min(offsets) < 1:
        raise InputError(None, f"env.obs.future_offsets must be one or more frames ahead (each >= 1), got "
                               f"{list(offsets)}")
    if not (0.0 <= cfg.env.action.target_lowpass < 1.0):
        raise InputError(None, f"env.action.target_lowpass must be in [0, 1), got {cfg.env.action.target_lowpass}")
    if not (math.isfinite(cfg.smooth_reference_s) and cfg.smooth_reference_s >= 0):
        raise InputError(None, f"smooth_reference_s must be a finite number >= 0, got {cfg.smooth_reference_s}")


def warp_device(device: str) -> str:
    """The Warp device of a run on `device` (a CleanConfig's torch device): "cuda:0" for a CUDA device, else "cpu"."""
    return "cuda:0" if device.startswith("cuda") else "cpu"


def check_setting(hints: dict, key: str, value, where: str) -> None:
    """A setting `key` of a dataclass whose type hints are `hints`: InputError naming `where` for an unknown key or
    a value of the wrong type."""
    if key not in hints:
        raise InputError(where, f"unknown setting {key!r} (known: {', '.join(hints)})")
    if not _matches(value, hints[key]):
        raise InputError(where, f"setting {key!r} must be {_type_text(hints[key])}, got {value!r}")


def read_toml(path: str | Path, what: str = "config file") -> dict:
    """The tables of a TOML file; InputError for a missing file or malformed TOML."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, f"{what} not found")
    try:
        return tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise InputError(path, f"malformed TOML: {err}") from None


def _override(obj, values: dict, where: str):
    hints = typing.get_type_hints(type(obj))
    for key, value in values.items():
        current = getattr(obj, key, None)
        if key in hints and dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise InputError(where, f"setting {key!r} must be a table")
            _override(current, value, where)
            continue
        check_setting(hints, key, value, where)
        setattr(obj, key, tuple(value) if isinstance(current, tuple) else value)


def load_config(path: str | Path | None, base: CleanConfig | None = None) -> CleanConfig:
    """The dataclass defaults, overridden by a TOML file whose tables mirror the dataclasses ([env.sim], [ppo]...)."""
    cfg = base or CleanConfig()
    if path is None:
        return cfg
    _override(cfg, read_toml(path), str(path))
    return cfg


def config_to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def config_from_json(path: str | Path) -> CleanConfig:
    """The CleanConfig a run directory's config.json holds (as written by `config_to_dict`)."""
    import json

    path = Path(path)
    try:
        values = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise InputError(path, f"cannot read run config: {err}") from None
    cfg = CleanConfig()
    _override(cfg, values, str(path))
    return cfg
