"""The reference clip on the device: what the tracking kernels compare the simulation with.

The clip is resampled to the control rate, turned into per-frame joint coordinates, body transforms and velocities
(`reference_math`), and its per-frame penetration depth rho_t (self and inter-character, from the analysis kernels)
is kept per character. Arrays of the M characters are stacked along the frame axis: row m * F + f.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import warp as wp

from .. import quat
from ..clip import Clip
from .layout import JointLayout
from ..retime import extend_past_end, resample, resampled_frame_count
from .reference_math import ReferenceArrays, reference_arrays, stack_references


@dataclass
class Reference:
    frames: int  # F, control frames per character
    fps: float  # the control rate the reference was resampled to
    num_characters: int
    host: ReferenceArrays  # float64 NumPy, stacked [M*F, ...]
    rho_host: np.ndarray  # [M, F] penetration depth of each character's reference, m
    root_pos: wp.array
    start_root_pos: wp.array  # [M*F] where resets put the root: root_pos raised out of the ground (`start_lift`)
    root_rot: wp.array
    root_lin_vel: wp.array  # [M*F] the root's velocities and the joint rates resets give (`start_velocity`)
    root_ang_vel: wp.array
    q: wp.array
    qd: wp.array
    body_pos: wp.array
    body_rot: wp.array
    body_lin_vel: wp.array
    body_ang_vel: wp.array
    observed_body_pos: wp.array  # [M*F] what the observation's future frames show: body_pos, or another clip's
    observed_body_lin_vel: wp.array
    rho: wp.array  # [M*F] what the relaxed error subtracts kappa times: rho_host, or it spread in time (slack_speed)
    pose_weight: wp.array  # [M*F, B] weight of each body's pose error in the reward (1; more on keyed joints)
    start_frames: torch.Tensor  # frames where reference state initialisation may start an episode
    resolvable_frames: torch.Tensor  # frames self-penetration alone keeps from RSI (settled first, they may start)
    start_prob: torch.Tensor | None = None  # [len(start_frames)] RSI probability of each, None: uniform
    frame_weight: torch.Tensor | None = None  # [M*F] reward multiplier per reference frame (keyed frames), None: 1
    target_offset: wp.array = None  # [M*F, Q] added to the PD targets at each frame (`edit_feedforward`), or None
    pd_base_q: wp.array = None  # [M*F, Q] the coordinates the PD target's base reads, when not q (`build_reference`)
    props: list = None  # the control-rate clip's props (radius, mass, material), for the scene
    asset: str | None = None  # the character asset the clip references (None: warpclean's humanoid)
    num_props: int = 0
    prop_pos: wp.array = None  # [P*F] recorded prop centre, world
    prop_rot: wp.array = None
    prop_vel: wp.array = None
    prop_ang_vel: wp.array = None
    played_frames: int | None = None  # the clip's own control frames; the rest of `frames` is the tail past its end
    # [F] per frame, the last frame an episode started there may reach (several clips one after the other: its own
    # clip's end, `prior.reference_set`); None: frames - 1
    episode_last: torch.Tensor | None = None

    def __post_init__(self):
        if self.played_frames is None:
            self.played_frames = self.frames

    def pd_base_q_torch(self) -> torch.Tensor:
        """The joint coordinates the PD target's SLERP base reads: q, or another clip's (`build_reference`)."""
        return wp.to_torch(self.q if self.pd_base_q is None else self.pd_base_q)

    def extent_xy(self) -> tuple[float, float]:
        """How far the reference's bodies and props reach over the clip along world X and Y, m."""
        pts = self.host.body_pos_w.reshape(-1, 3)
        if self.num_props:
            pts = np.concatenate([pts, self.prop_pos.numpy().reshape(-1, 3)])
        span = pts.max(axis=0) - pts.min(axis=0)
        return float(span[0]), float(span[1])


def character_penetration(clip: Clip, device: str | None = None) -> np.ndarray:
    """rho_t per character [M, T]: the max of its self-penetration and its inter-character penetration."""
    return _penetration_and_floating(clip, device)[0]


def _penetration_and_floating(clip: Clip, device: str | None, report=None
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """rho_t [M, T] (`character_penetration`), the inter-character part of it [T] (zeros for one character), how
    high each character floats where nothing holds it up [M, T] (the analysis' `unsupported_height_m`) and the
    height of its lowest point [M, T] (negative: under the ground), m. report: `analyze(clip)` where made already."""
    if report is None:
        from ..analysis.artifacts import analyze

        report = analyze(clip, device=device)
    rho = np.asarray(report.self_penetration_m, dtype=np.float64).T.copy()
    inter = np.zeros(clip.frames)
    if report.inter_penetration_m is not None:  # any contact across characters counts for each of them
        inter = np.asarray(report.inter_penetration_m, dtype=np.float64)
        rho = np.maximum(rho, inter[None])
    return (rho, inter, np.asarray(report.unsupported_height_m, dtype=np.float64).T.copy(),
            np.asarray(report.lowest_point_m, dtype=np.float64).T.copy())


def slide_slack_m(clip: Clip) -> np.ndarray:
    """How far each character's root has drifted against its planted feet [M, T], m (`edit.stance_hold`; zero for
    a character that never plants a foot)."""
    from ..edit.stance_hold import drift_offsets

    return np.stack([np.zeros(clip.frames) if d is None else np.linalg.norm(d, axis=1)
                     for d in drift_offsets(clip)])


def start_lift(lowest_m: np.ndarray, rest_depth_m: float) -> np.ndarray:
    """How far resets raise each character's root at each frame [M, F], m: its reference's depth under the ground
    beyond `rest_depth_m` (`StartCfg.ground_rest_depth`).

    A captured clip whose feet go through the floor (a misestimated ground plane; the DeepMimic roll and crawl reach
    9-11 cm under it) would start its episodes with the bodies inside the ground, and the contacts throw the
    character up (8 cm under: 1.4 m/s up in the first control step, benchmarks/RESULTS.md), as bodies started inside
    each other do. Raised, the start pose rests on the ground instead; the reference the policy tracks stays as
    captured."""
    return np.maximum(-np.asarray(lowest_m, dtype=np.float64) - rest_depth_m, 0.0)


def spread_penetration(rho: np.ndarray, drop_per_frame: float) -> np.ndarray:
    """rho [M, F] dilated in time by a cone: out_t = max_u (rho_u - drop_per_frame * |t - u|).

    The relaxed error max(d - kappa*rho_t, 0) gives a character slack only while its reference interpenetrates; a
    character that stepped aside of another must leave that slack, and get it, at a speed it can move at, not within
    one frame. Measured on the duo demo (CPU, benchmarks/RESULTS.md): no clear gain there, its walkers stop at the
    crossing rather than fall a little behind. A forward and a backward pass give the cone exactly.
    drop_per_frame <= 0: rho unchanged."""
    rho = np.asarray(rho, dtype=np.float64)
    if drop_per_frame <= 0 or rho.shape[-1] < 2:
        return rho.copy()
    out = rho.copy()
    for t in range(1, out.shape[-1]):
        out[..., t] = np.maximum(out[..., t], out[..., t - 1] - drop_per_frame)
    for t in range(out.shape[-1] - 2, -1, -1):
        out[..., t] = np.maximum(out[..., t], out[..., t + 1] - drop_per_frame)
    return out


def control_frame_weight(weight: np.ndarray, clip_fps: float, control_hz: float, frames: int) -> np.ndarray:
    """Per-clip-frame weights [M, T, ...] at the control rate [M, F, ...]: each clip frame lands on its nearest
    control frame, which keeps the largest weight landing on it (a keyed 120 fps frame is not averaged away); others
    stay 1."""
    weight = np.asarray(weight, np.float64)
    out = np.ones((weight.shape[0], frames) + weight.shape[2:])
    k = np.minimum(np.rint(np.arange(weight.shape[1]) * control_hz / clip_fps).astype(int), frames - 1)
    for m in range(weight.shape[0]):
        np.maximum.at(out[m], k, weight[m])
    return out


@dataclass
class ReferenceOverrides:
    """What a caller changes about the reference built from a clip, each None for the clip's own (a re-clean sets
    them; see `build_reference` for each one's meaning)."""

    frame_weight: np.ndarray | None = None
    """Reward multiplier per character and clip frame [M, T]."""
    pose_weight: np.ndarray | None = None
    """Weight of each body's pose error per character, clip frame and body [M, T, B]."""
    start_weight: np.ndarray | None = None
    """Relative chance [T] that RSI starts an episode at each clip frame."""
    observed: Clip | None = None
    """The clip the observation's future frames show."""
    feedforward_base: Clip | None = None
    """The clip whose edit by the reference clip has its velocity fed forward into the PD targets."""
    pd_base: Clip | None = None
    """The clip whose joint coordinates the PD target's base reads."""
    start_velocity: Clip | None = None
    """The clip whose root velocities and joint rates resets give."""


def reference_for(clip: Clip, env_cfg, device, overrides: ReferenceOverrides | None = None,
                  analysis=None) -> Reference:
    """`build_reference` with the settings a `TrackingEnvCfg` holds (control rate, termination's slack and tail,
    start's ground rest depth, action's velocity feed-forward), the config passed whole; analysis: `analyze(clip)`
    where made already."""
    o = overrides or ReferenceOverrides()
    term = env_cfg.termination
    return build_reference(clip, env_cfg.sim.control_hz, device, term.rsi_max_penetration,
                           frame_weight=o.frame_weight, pose_weight=o.pose_weight, start_weight=o.start_weight,
                           slack_speed=term.slack_speed, kappa=term.kappa, float_slack=term.float_slack,
                           ground_rest_depth=env_cfg.start.ground_rest_depth, observed=o.observed,
                           feedforward_base=o.feedforward_base,
                           velocity_feedforward_gain=env_cfg.action.velocity_feedforward, tail_s=term.tail_s,
                           pd_base=o.pd_base, start_velocity=o.start_velocity, analysis=analysis,
                           slide_slack=term.slide_slack)


def build_reference(clip: Clip, control_hz: float, device, rsi_max_penetration: float = 0.02,
                    min_frames_left: int = 4, frame_weight: np.ndarray | None = None,
                    pose_weight: np.ndarray | None = None, start_weight: np.ndarray | None = None,
                    slack_speed: float = 0.0, kappa: float = 3.0, float_slack: float = 0.0,
                    ground_rest_depth: float = 0.004, observed: Clip | None = None,
                    feedforward_base: Clip | None = None, velocity_feedforward_gain: float = 0.0,
                    tail_s: float = 0.0, pd_base: Clip | None = None,
                    start_velocity: Clip | None = None, analysis=None, slide_slack: float = 0.0) -> Reference:
    """frame_weight: optional reward multiplier per character and clip frame [M, T] (keyed frames weigh more).
    pose_weight: optional weight of each body's pose error per character, clip frame and body [M, T, B] (the joints
    an animator keyed weigh more about their keys); None: 1 everywhere.
    start_weight: optional relative chance [T] that RSI starts an episode at each clip frame (the lead-up to keys);
    None: every valid start frame alike.
    slack_speed: m/s at which the termination's slack kappa*rho builds up before and fades after a penetration
    (`spread_penetration`); 0: rho_t as it is (the paper). RSI still skips the frames whose own rho is high.
    float_slack: times the reference's unsupported height (`analysis.support`) added to the slack kappa*rho; 0: the
    paper (needs kappa > 0: the kernels relax by kappa times the slack array).
    ground_rest_depth: resets raise a root whose reference is deeper than this in the ground (`start_lift`), m.
    observed: optional clip (same frames, fps and characters as `clip`) whose body positions and velocities the
    observation's future frames show, while the PD base, reward, termination and resets follow `clip`: a warm
    re-clean shows the previous policy the reference it learnt on, with the keys in (`reclean`); None: `clip`.
    feedforward_base: optional clip (matching `clip` as `observed` does): the PD targets get the velocity of `clip`'s
    edit of it fed forward (`edit_feedforward`: a re-clean's keys, `clip` the refined clip with them, this without).
    velocity_feedforward_gain: times `clip`'s own joint velocity fed into the PD targets (`target_offsets`,
    `ActionCfg.velocity_feedforward`); 0: none (the paper).
    tail_s: seconds of reference past the clip's last frame, every track carried on at its last velocity
    (`extend_past_end`; `TerminationCfg.tail_s`): episodes run on into it, RSI never starts there, and
    `played_frames` counts the clip's own frames, which the playback records.
    pd_base: optional clip (matching `clip` as `observed` does) whose joint coordinates the PD target's base reads
    (SLERP(q_t, q_base_t+1, alpha) + residual), while reward, termination and resets follow `clip`: a warm re-clean's
    previous reference with the keys in, the base its policy was trained on (`RecleanCfg.pd_base`); None: `clip`.
    start_velocity: optional clip (matching `clip` as `observed` does) whose root velocities and joint rates resets
    give, the pose still `clip`'s: a warm re-clean's previous reference with the keys in, so that its playback starts
    as the previous run's did (`RecleanCfg.start_velocity`); None: `clip`.
    analysis: `analyze(clip)` where the caller made it already, used when the control-rate clip is `clip` itself
    (at the control rate, no tail): each clip state is analysed once.
    slide_slack: times the reference root's drift against its planted feet (`slide_slack_m`) added to the slack
    kappa*rho; 0: the paper (needs kappa > 0)."""
    if (float_slack > 0 or slide_slack > 0) and kappa <= 0:
        raise ValueError("float_slack and slide_slack need kappa > 0: the relaxed error subtracts kappa times the "
                         "slack array")
    layout = JointLayout.from_character(clip.characters[0].character)
    played = resampled_frame_count(clip.frames, clip.fps, control_hz)
    tail = int(np.ceil(tail_s * clip.fps - 1e-9)) if tail_s > 0 else 0
    if tail:  # every clip that must match `clip` frame for frame carries on the same way
        analysis = None  # the caller's is of the clip without its tail
        extended = {}  # one extension per clip: a re-clean passes its observed clip as pd_base and start_velocity

        def carry_on(c: Clip | None) -> Clip | None:
            if c is not None and id(c) not in extended:
                extended[id(c)] = extend_past_end(c, tail)
            return None if c is None else extended[id(c)]

        clip, observed, feedforward_base, pd_base, start_velocity = map(
            carry_on, (clip, observed, feedforward_base, pd_base, start_velocity))
    given = clip
    ctrl, host = _control_rate_arrays(clip, control_hz, layout)
    rho, inter, floating, lowest = _penetration_and_floating(ctrl, str(device), analysis if ctrl is given else None)
    f = ctrl.frames
    shown = host if observed is None else _matching_arrays(observed, clip, control_hz, layout)

    def matching(other: Clip) -> ReferenceArrays:  # the observed clip's arrays are not made twice
        return shown if other is observed else _matching_arrays(other, clip, control_hz, layout)

    base_q = None if feedforward_base is None else matching(feedforward_base).q
    pd_q = None if pd_base is None else matching(pd_base).q
    moving = host if start_velocity is None else matching(start_velocity)
    lag = np.divide(layout.damping, layout.stiffness, out=np.zeros(len(layout.damping)), where=layout.stiffness > 0)
    offset = target_offsets(host.q, base_q, lag, control_hz, f, velocity_feedforward_gain)
    playable = np.ones(f, bool)
    playable[max(f - min_frames_left, 1):] = False  # an episode needs a few frames to play
    playable[played:] = False  # and starts in the clip, not in the tail past its end
    ok = (rho.max(axis=0) <= rsi_max_penetration) & playable
    # frames only self-penetration excludes: settling moves the joints out of each other (the root stays), which
    # cannot part two characters (`TrackingEnv._resolve_start_frames`, StartCfg.resolve_penetrating)
    resolvable = ~ok & playable & (inter <= rsi_max_penetration)
    if not ok.any():
        ok[0] = True  # a clip penetrating everywhere still trains from its first frame (resolved, if it may be)
    dev = device

    def arr(x, dtype):
        return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=dtype, device=dev)

    props = list(ctrl.props)
    if props:
        pos = np.concatenate([p.pos_w for p in props])
        rot = np.concatenate([quat.continuous(p.rot_w) for p in props])
        vel = np.concatenate([np.gradient(p.pos_w, 1.0 / control_hz, axis=0) for p in props])
        ang = np.concatenate([_angular_velocity(quat.continuous(p.rot_w), control_hz) for p in props])
    else:
        pos = rot = vel = ang = None
    # what the termination and reward kernels relax by; rho_host stays the reference's own (settling, logs)
    slack_rho = spread_penetration(rho, slack_speed / (kappa * control_hz)) if kappa > 0 else rho
    if float_slack > 0:  # in rho's units: the kernels subtract kappa * slack_rho
        slack_rho = slack_rho + float_slack * floating / kappa
    if slide_slack > 0:
        slack_rho = slack_rho + slide_slack * slide_slack_m(ctrl) / kappa
    lift_z = np.zeros_like(host.root_pos_w)  # resets put the root here above the reference's (`start_lift`)
    lift_z[:, 2] = start_lift(lowest, ground_rest_depth).reshape(-1)
    body_pos, body_lin_vel = arr(host.body_pos_w, wp.vec3), arr(host.body_lin_vel_w, wp.vec3)
    return Reference(
        frames=f, fps=control_hz, num_characters=len(ctrl.characters), host=host, rho_host=rho, asset=clip.asset,
        root_pos=arr(host.root_pos_w, wp.vec3), root_rot=arr(host.root_rot_w, wp.quat),
        start_root_pos=arr(host.root_pos_w + lift_z, wp.vec3),
        root_lin_vel=arr(moving.root_lin_vel_w, wp.vec3), root_ang_vel=arr(moving.root_ang_vel_w, wp.vec3),
        q=wp.array(host.q.astype(np.float32), dtype=float, device=dev),
        qd=wp.array(moving.qd.astype(np.float32), dtype=float, device=dev),
        body_pos=body_pos, body_rot=arr(host.body_rot_w, wp.quat),
        body_lin_vel=body_lin_vel, body_ang_vel=arr(host.body_ang_vel_w, wp.vec3),
        # without an observed clip the observation reads the same device arrays, not a copy of them
        observed_body_pos=body_pos if shown is host else arr(shown.body_pos_w, wp.vec3),
        observed_body_lin_vel=body_lin_vel if shown is host else arr(shown.body_lin_vel_w, wp.vec3),
        rho=wp.array(slack_rho.reshape(-1).astype(np.float32), dtype=float, device=dev),
        pose_weight=wp.array(np.ones(host.body_pos_w.shape[:2], np.float32) if pose_weight is None
                             else control_frame_weight(pose_weight, clip.fps, control_hz, f).reshape(
                                 len(ctrl.characters) * f, -1).astype(np.float32), dtype=float, device=dev),
        start_frames=torch.as_tensor(np.flatnonzero(ok), dtype=torch.long),
        resolvable_frames=torch.as_tensor(np.flatnonzero(resolvable), dtype=torch.long),
        start_prob=None if start_weight is None else _start_prob(start_weight, ok, clip.fps, control_hz, f),
        frame_weight=None if frame_weight is None else torch.as_tensor(
            control_frame_weight(frame_weight, clip.fps, control_hz, f).reshape(-1), dtype=torch.float32,
            device=wp.device_to_torch(wp.get_device(str(dev)))),
        target_offset=None if offset is None else wp.array(offset.astype(np.float32), dtype=float, device=dev),
        pd_base_q=None if pd_q is None else wp.array(pd_q.astype(np.float32), dtype=float, device=dev),
        props=props, num_props=len(props),
        prop_pos=None if pos is None else arr(pos, wp.vec3), prop_rot=None if rot is None else arr(rot, wp.quat),
        prop_vel=None if vel is None else arr(vel, wp.vec3), prop_ang_vel=None if ang is None else arr(ang, wp.vec3),
        played_frames=min(played, f),
    )


def velocity_feedforward(q: np.ndarray, kd_over_kp: np.ndarray, control_hz: float, frames: int) -> np.ndarray:
    """PD target offsets [M*F, Q] that feed the velocity of joint coordinates q [M*F, Q] forward: (kd / kp) times
    their rate over each control step (frame f to f + 1; 0 at the last frame), per coordinate and character, each
    step's difference taken across the +-pi seam.

    The drive is a position servo, kp (q* - q) - kd qd: a target that moves at w lags kd / kp * w behind (0.1 s
    here), and at the effort limit the joint cannot move faster than effort / kd (2.5 rad/s at the shoulder). A key
    that turns a joint 89 deg within a quarter second, or a landing's knee, needs far more; offset by kd / kp * qd*
    the same drive gives kp (q* - q) + kd (qd* - qd), a servo that tracks the target's velocity."""
    q = np.asarray(q, np.float64).reshape(-1, frames, np.shape(q)[-1])
    rate = np.zeros_like(q)
    rate[:, :-1] = (np.mod(q[:, 1:] - q[:, :-1] + np.pi, 2.0 * np.pi) - np.pi) * control_hz
    return (rate * np.asarray(kd_over_kp, np.float64)).reshape(-1, q.shape[-1])


def edit_feedforward(q: np.ndarray, base_q: np.ndarray, kd_over_kp: np.ndarray, control_hz: float,
                     frames: int) -> np.ndarray:
    """`velocity_feedforward` of an edit, q - base_q (a re-clean's keys): only the edit is fed forward, so where the
    keys change nothing the offset is 0 and the previous policy's dynamics stay as they were."""
    return velocity_feedforward(np.asarray(q, np.float64) - base_q, kd_over_kp, control_hz, frames)


def target_offsets(q: np.ndarray, base_q: np.ndarray | None, kd_over_kp: np.ndarray, control_hz: float,
                   frames: int, reference_gain: float) -> np.ndarray | None:
    """What `Reference.target_offset` holds: `reference_gain` times the reference's own velocity fed forward
    (`ActionCfg.velocity_feedforward`), plus the rest of an edit's (`edit_feedforward`, when `base_q` is given) in
    full: gain g gives g * ff(q) + (1 - g) * ff(q - base_q). None when nothing is fed forward."""
    parts = []
    if reference_gain != 0.0:
        parts.append(reference_gain * velocity_feedforward(q, kd_over_kp, control_hz, frames))
    if base_q is not None and reference_gain != 1.0:
        parts.append((1.0 - reference_gain) * edit_feedforward(q, base_q, kd_over_kp, control_hz, frames))
    return sum(parts) if parts else None


def _matching_arrays(observed: Clip, clip: Clip, control_hz: float, layout: JointLayout) -> ReferenceArrays:
    """The reference arrays of `observed`, which must match `clip` frame for frame (`build_reference`)."""
    if observed.frame_layout != clip.frame_layout:
        def says(c):
            return f"{c.frames} frames at {c.fps:g} fps, characters {c.frame_layout[2]}"
        raise ValueError(f"the observed clip ({says(observed)}) does not match the reference ({says(clip)})")
    return _control_rate_arrays(observed, control_hz, layout)[1]


def _control_rate_arrays(clip: Clip, control_hz: float, layout: JointLayout) -> tuple[Clip, ReferenceArrays]:
    """`clip` resampled to the control rate (as it is when already there) and its stacked reference arrays."""
    ctrl = resample(clip, control_hz) if abs(clip.fps - control_hz) > 1e-9 else clip
    return ctrl, stack_references([reference_arrays(c, control_hz, layout) for c in ctrl.characters])


def _start_prob(start_weight: np.ndarray, ok: np.ndarray, clip_fps: float, control_hz: float,
                frames: int) -> torch.Tensor:
    """RSI probability of each valid start frame (`ok` [F]) from per-clip-frame weights [T]: each control frame
    takes the weight of its nearest clip frame."""
    start_weight = np.asarray(start_weight, np.float64)
    nearest = np.minimum(np.rint(np.arange(frames) * clip_fps / control_hz).astype(int), len(start_weight) - 1)
    w = start_weight[nearest][ok]
    if not (np.isfinite(w).all() and (w >= 0).all() and w.sum() > 0):
        raise ValueError("start weights must be finite, >= 0 and not all zero on the valid start frames")
    return torch.as_tensor(w / w.sum(), dtype=torch.float32)


def _angular_velocity(rot: np.ndarray, fps: float) -> np.ndarray:
    """World angular velocity [T, 3] of an orientation track by central differences of the rotation."""
    out = np.zeros((rot.shape[0], 3))
    if rot.shape[0] > 1:
        d = quat.to_rotvec(quat.mul(rot[1:], quat.conj(rot[:-1]))) * fps  # per interval
        out[0], out[-1] = d[0], d[-1]
        out[1:-1] = 0.5 * (d[1:] + d[:-1])
    return out
