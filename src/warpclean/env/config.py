"""Typed configuration of the tracking env. Every default says why it is what it is.

Units: seconds, metres, radians, Hz. A TOML file given with `--config` overrides these field by field
(see `warpclean.train.config.load_config`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import warp as wp


@dataclass
class SimCfg:
    control_hz: float = 30.0
    """Policy rate. DeepMimic's 30 Hz: fast enough for walking and kicks, and the reference is resampled to it."""
    substeps: int = 8
    """Physics steps per control step: 8 x 30 Hz = 240 Hz, MimicKit's Newton setting (the issue asks >= 240 Hz).
    Even, so that a CUDA graph of the substep loop (which swaps the two states) leaves state_0 in place."""
    friction: float = 1.0
    """Ground and body friction coefficient (the reference MJCF uses 1.0)."""
    body_friction: float | None = None
    """Friction of the characters' own shapes, None: `friction`. MuJoCo takes the larger of two geoms' friction, so
    below `friction` it changes body-body contacts (an arm against the torso, two characters) and leaves the feet on
    the ground as they are (a prop's contacts take the larger of the two too). Not in the paper: made to test whether
    arms driven into the torso stick there (the jump with the arm artifact, benchmarks/RESULTS.md)."""
    solver: str = "newton"
    """MuJoCo constraint solver; Newton's default, as MimicKit uses it."""
    integrator: str = "implicitfast"
    """Stable with stiff PD drives at 240 Hz."""
    cone: str = "pyramidal"
    iterations: int = 20
    """Solver iterations. MimicKit uses 100; 20 converge for a humanoid in contact at 240 Hz and cost a fifth."""
    ls_iterations: int = 10
    warn_linesearch_limit: bool = False
    """Let mujoco-warp print a line every step in which some world's line search stops at `ls_iterations` (two a
    PPO iteration on the H100, interleaved with the progress bar). Off: the cap is chosen (the solver goes on with
    the step it has); the overflows that lose contacts or constraints still print."""
    impratio: float = 1.0
    nconmax_per_world: int | None = 160
    """Contacts per world: feet boxes plus self- and inter-character contacts. 64 overflowed mujoco-warp's
    narrowphase on the H100 with self-collision on (contacts dropped); its own estimate overflowed on the CPU."""
    njmax_per_world: int | None = 256
    contact_gap: float | None = 0.0
    """Distance (m) beyond contact at which MuJoCo still records a pair as an inactive contact, one the constraint
    solver ignores (Newton's `rigid_gap`; None keeps Newton's 0.1 m). We read no contacts, so such records are
    pure cost: at 0.1 m the demo's 32 MuJoCo C worlds held about 1000 contacts of which 120 were touching, and
    stepped 12-20% slower than at 0, with the same motion to the bit on MuJoCo C and mujoco-warp
    (benchmarks/RESULTS.md); on mujoco-warp they also fill `nconmax_per_world`."""
    body_contact_timeconst: float | None = 0.01
    """MuJoCo contact time constant (s, damping ratio 1) between the characters' own bodies: self-contacts and
    contacts between characters; None (or 0.02) keeps Newton's default, as every other contact. MuJoCo's soft
    contact lets a body moving at v into another sink about 0.37 v timeconst before it stops it: a swing foot at
    3 m/s into the other walker's shin, 2.5 cm at 0.02 s (duo_push), and the demo's hands 1.65 cm into the torso.
    The same policies at 0.01 (no retraining): 0.73 and 0.71 cm, the rest of the playback unchanged
    (benchmarks/RESULTS.md). Contacts with the ground and with props keep 0.02 s (the characters' shapes get a tiny
    solmix, so MuJoCo takes those contacts' parameters almost wholly from the other geom). Not below 2 physics steps
    (8.3 ms at 240 Hz): MuJoCo's refsafe clamps it there."""
    use_mujoco_cpu: bool | None = None
    """MuJoCo C instead of mujoco-warp; None picks MuJoCo C on the CPU device and mujoco-warp on CUDA. On the CPU
    MuJoCo C gives about 18x the control steps/s of mujoco-warp on Warp's CPU device (1.2-1.4 k vs 60-80, 2-core
    CPU, `bench_env.py`) and the same motion (2e-7 m apart after 48 substeps, tests/env/test_tracking_env.py); its
    worlds become copies placed apart in one simulated world (see `scene.py`)."""
    cuda_graph: bool = True
    """Capture the substep loop in a CUDA graph on GPU."""

    @property
    def physics_dt(self) -> float:
        return 1.0 / (self.control_hz * self.substeps)

    def mujoco_cpu_on(self, device) -> bool:
        """Whether the scene on this device runs MuJoCo C (the `use_mujoco_cpu` choice resolved)."""
        if self.use_mujoco_cpu is not None:
            return bool(self.use_mujoco_cpu)
        return not wp.get_device(device).is_cuda


@dataclass
class ActionCfg:
    residual_scale: float = 0.1
    """rad per unit of policy output for the residual rotation: 5.7 deg at PPO's initial std of 1. With 0.25
    (14 deg of noise per joint at 30 Hz) the demo's CPU training plateaued at a mean episode of 29 steps and the
    angular-velocity reward stayed at 0; with 0.1 the deterministic playback held the whole clip after 6 minutes
    (benchmarks/RESULTS.md)."""
    pd_base: str = "hybrid"
    """"hybrid": SLERP(q_t, q_ref_{t+1}, alpha) (+) residual, the paper's base; "next": q_ref_{t+1} (+) residual."""
    target_lowpass: float = 0.0
    """Fraction of the previous PD target kept each control step: target = k * previous + (1 - k) * new, per joint
    coordinate, restarting with each episode (`kernels.tracking.lowpass_targets`). Targets that change smoothly
    give a smoother body where a policy's output wobbles from step to step; the servo then lags by about
    k / (1 - k) control steps more. 0 (the paper, and what the shipped policies were trained with): off."""
    velocity_feedforward: float = 0.0
    """Times the reference's joint velocity fed into the PD targets, as the offset (kd / kp) * qd_ref that turns the
    position servo into kp (q* - q) + kd (qd* - qd) (`reference.target_offsets`). The servo alone lags a moving
    target by kd / kp = 0.1 s, which fast motion (a jump's landing, a kick) has to learn to lead with residuals.
    0 (the paper, and what the shipped policies were trained with): none; 1: the whole velocity. A policy plays
    back only under the gain it was trained with."""


@dataclass
class ObsCfg:
    future_offsets: tuple[int, ...] = (1, 2, 3)
    """Reference frames ahead (in control steps, each >= 1) whose joint positions/velocities the policy sees: the
    paper's three next frames; a longer window (e.g. 1, 2, 3, 5, 10, 15: half a second at 30 Hz) shows the policy a
    landing or a turn before it comes (`benchmarks/configs/ppo_future_window.toml`)."""


@dataclass
class RewardCfg:
    """reward = sum of w_i * exp(-k_i * error_i) (DeepMimic's form), with the position error relaxed by kappa*rho."""

    w_pose: float = 0.5
    """Joint orientation term (DeepMimic's pose term: 0.65 with exp(-2 sum theta^2))."""
    k_pose: float = 2.0
    w_vel: float = 0.1
    """Angular velocity term (DeepMimic: 0.1, exp(-0.1 sum |dw|^2))."""
    k_vel: float = 0.1
    w_pos: float = 0.25
    """Relaxed world-space joint position term: the paper's adaptive term, replacing DeepMimic's end-effector one."""
    k_pos: float = 10.0
    w_end_effector: float = 0.15
    """Hands and feet relative to the root, relaxed like the position term: DeepMimic's end-effector term (0.15,
    exp(-40 sum |dp|^2)). The mean-over-bodies position term barely sees one foot; without this the demo's simulated
    step skims the ground 1.5 cm up where the reference lifts the foot 8 cm (`kernels/end_effector.py`)."""
    k_end_effector: float = 40.0
    w_root: float = 0.15
    """Root height and orientation, what keeps the character from folding or floating (DeepMimic's COM term: 0.1)."""
    k_root: float = 5.0
    w_energy: float = 0.05
    """Energy regularisation (the paper's third term): exp(-k * mechanical power per kg)."""
    k_energy: float = 0.1
    w_object: float = 0.2
    """Object tracking (clips with props): exp(-k_object_pos |x - x_ref|^2 - k_object_vel |v - v_ref|^2) added to
    every character's reward; what makes a missed contact (phantom contact) real."""
    k_object_pos: float = 10.0
    k_object_vel: float = 0.1
    w_foot_slip: float = 0.15
    """Feet that touch the ground stay put: exp(-k_foot_slip sum |v_xy|^2 over feet in contact). Not in the paper;
    the tracking terms alone let the demo's fine-tune skate more than its input (benchmarks/RESULTS.md), and on a
    clip whose reference slides they pull the foot along."""
    k_foot_slip: float = 40.0
    foot_contact_height: float = 0.03
    """A simulated foot is in contact while its lowest point is below this, m (the analysis' stance height, 2.5 cm,
    plus a little for the solver's contact margin)."""
    w_action_rate: float = 0.05
    """Smooth output: exp(-k_action_rate mean |a_t - a_{t-1}|^2) over the action components (legged-gym's action
    rate penalty, as a bounded term). What keeps the deterministic playback from jittering."""
    k_action_rate: float = 1.0


@dataclass
class TerminationCfg:
    kappa: float = 3.0
    """Slack per metre of reference penetration: relaxed d = max(d - kappa*rho, 0) (the paper's 3.0)."""
    threshold: float = 0.5
    """Episode ends when any joint's relaxed world-space error exceeds this, m (the paper's 0.5)."""
    slack_speed: float = 0.0
    """m/s at which the slack kappa*rho_t builds up before a penetration and fades after it (rho dilated in time,
    `reference.spread_penetration`). 0 is the paper: the slack is there only on the frames whose reference
    penetrates, so a character that stepped aside of another must be back within 0.5 m on the next frame. Not in
    the paper; benchmarks/configs/ppo_slack_ramp.toml tried 1 m/s on the duo: no clear gain (benchmarks/RESULTS.md)."""
    float_slack: float = 0.0
    """Times the reference's unsupported height (`analysis.support`: its lowest point above the ground on frames
    where its centre of mass does not fall at g, i.e. it floats) added to the slack kappa*rho_t. A character on the
    ground must be that far under a floating reference, which the penetration slack does not forgive: the corrupted
    jump's smoothed root leaves its crouching feet 15-20 cm up (benchmarks/RESULTS.md). 0 is the paper; 1 forgives the
    whole height (benchmarks/configs/ppo_float_slack.toml)."""
    slide_slack: float = 0.0
    """Times the reference root's accumulated drift against its planted feet (`edit.stance_hold.drift_offsets`: how
    far a capture's sliding root has run ahead of where its stance feet put the body) added to the slack
    kappa*rho_t: the paper's relaxation carried over to foot sliding, so a character that stands on its feet may fall
    behind a drifting root instead of shuffling after it. 0 is the paper; 1 forgives the whole drift
    (benchmarks/configs/ppo_slide_slack.toml)."""
    rsi_max_penetration: float = 0.02
    """Reference state initialisation skips frames where the reference interpenetrates deeper than this, m:
    starting bodies inside each other makes contacts explode."""
    settle_above: float = 0.005
    """The deterministic playback starts at frame 0 whatever it holds; where the reference interpenetrates deeper
    than this there (m), the start pose settles first (`TrackingEnv.settle_start`), or the refined clip would
    record the input's penetration in its first frames."""
    settle_control_steps: int = 10
    """Control steps the settling takes (root held at its reference pose, joints driven to the reference)."""
    tail_s: float = 0.0
    """Seconds training episodes run on past the clip's last frame, into a reference that carries every track on at
    its last velocity (`retime.extend_past_end`); the playback still records the clip's own frames. Without
    it the clip's last frame ends every episode that reaches it, nothing after it pays for what the last steps do,
    and the critic never sees a state there: on run_all the H200's policy swung a hand 2 cm into the pelvis in the
    last step alone, 0.8 cm at most elsewhere (benchmarks/RESULTS.md). 0 is the paper (and every figure measured
    without the tail)."""


@dataclass
class StartCfg:
    """Where reference state initialisation starts training episodes."""

    resolve_penetrating: bool = True
    """RSI also starts at frames whose reference penetrates itself (deeper than rsi_max_penetration), from a pose
    settled once at env construction (the playback's `settle_start`: the contacts push the limbs out of the body,
    the root held): the issue's "unless resolved first". Without it a clip whose arms are near the body all through
    leaves RSI few frames: the corrupted jump 3 of 160, none in the run-up to the take-off, and no training got past
    it; with it the jump with the arm artifact played past the take-off within 8 CPU minutes (benchmarks/RESULTS.md).
    Frames where two characters overlap stay out (settling cannot part them); not used with the re-clean's
    key-weighted starts. False: RSI that leaves those frames out (benchmarks/configs/ppo_plain_rsi.toml), as the oldest
    figures in RESULTS were measured."""
    ground_rest_depth: float = 0.004
    """Resets raise the root where the reference goes deeper than this into the ground, m (`reference.start_lift`):
    a start inside the ground throws the character up. 4 mm is about where the ground's soft contact holds the
    character at rest (the DeepMimic walk's first frame, 3.8 mm in, starts at 0.02 m/s); lifting to 0 would drop
    every such start onto the contact instead."""
    adaptive: bool = False
    """Start more episodes shortly before the frames where episodes fail (BeyondMimic's adaptive sampling): with
    uniform RSI the hard seconds of a clip (a jump's landing, a turn) get no more samples than the easy ones, and a
    short budget runs out before the policy gets past them."""
    uniform_share: float = 0.3
    """Share of starts drawn as without adaptation (uniform over valid start frames, or the re-clean's key weights),
    so that the parts the policy plays already are not forgotten."""
    failure_horizon_steps: float = 1000.0
    """Failure counts per frame are an exponential moving average over about this many env steps."""
    lookback_s: float = 1.5
    """A failure at frame f draws starts from f back to f - lookback (the run-up the policy needs), weighted
    exp(-(f - start) / (lookback / 3))."""


@dataclass
class TrackingEnvCfg:
    sim: SimCfg = field(default_factory=SimCfg)
    action: ActionCfg = field(default_factory=ActionCfg)
    obs: ObsCfg = field(default_factory=ObsCfg)
    reward: RewardCfg = field(default_factory=RewardCfg)
    termination: TerminationCfg = field(default_factory=TerminationCfg)
    start: StartCfg = field(default_factory=StartCfg)
    num_envs: int = 4096
    """Worlds in parallel. 4096 is where a single H100 is saturated by this humanoid (STACK-NOTES)."""
