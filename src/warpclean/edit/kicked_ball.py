"""A ball for a clip with a kick: put where the kicking foot strikes, its recorded flight the one that strike gives.

Issue 6's phantom contact on any kicking clip (our kick demo, the shared DeepMimic kick, a capture): the ball rests
on the ground `gap_m` short of the kicking foot at the strike frame (the capture "missed" the contact: the foot never
touches it) and from the next frame on flies as the strike would have launched it.

Two ways to make the flight (`KickedBallCfg.flight`). "simulated", the default: the clip's own foot, moved forward
by the gap, strikes the ball in the training solver and the ball's simulated path is the record (`strike_sim`):
where the foot meets the ball decides where it goes, and only a simulation gets that right for any foot path (the
DeepMimic kick's foot rises through a grounded ball and meets it above its equator, a ground ball that no launch
along the foot's travel describes). "impact": the analytic model below, which the kick demo keeps (its
keyed foot meets the ball at the equator, and its shipped policy was trained on that record).

Why the impact flight is derived from the foot and not chosen: a recorded flight faster than the foot could launch
is not a missed contact but a target no physics reaches. (The first kick demo recorded a 7.8 m/s ball off a foot
moving at 2.3 m/s; a trained policy pushed it off at 1 m/s.) The strike is the normal impact of the striking leg
(effective mass M: the foot and the shin, what swings into the ball) on a ball of mass m at rest, with restitution
e: |v_ball| = (1 + e) M / (M + m) |v_foot|, along the foot's own direction of travel (vertical part clamped to >=
0), or along its horizontal direction lofted by a given `loft_deg`. Why the foot's direction by default: the first
kick demo recorded a 25 deg loft off a foot rising at 10 deg, and the simulated ball, struck by a trained policy at
the recorded horizontal speed, left at 10.5 deg and landed 35 cm short (benchmarks/RESULTS.md): a loft
steeper than the foot's travel needs a strike under the ball that the clip's foot does not make, the same kind of
target as a launch faster than the foot.

Which restitution: the simulator's, not the ball's. SolverMuJoCo ignores a shape's restitution; its contact is a
critically damped spring (damping ratio 1), which lets go when its force turns to pull, at e^-2 = 0.135 of the
approach speed. Measured with the foot's box striking the ball head-on at 1-8 m/s: 0.11-0.14
(benchmarks/measure_strike_restitution.py, tests/edit/test_kicked_ball.py). A record launched with the ball's own 0.6
asks for a ball 1.4 times faster than the reference foot can strike in the simulator: the policy has to swing 40%
faster than the clip (benchmarks/RESULTS.md). The ball's restitution is still written to the USD prop,
for a DCC's physics.

Which frame, simulated: of the frames where the foot reaches below the ball's centre while rising or level at a
kick's speed, the one whose simulated strike sends the ball fastest, lifting it if any does (a foot on its way down
stamps on the ball). Which frame, impact: the fastest while the foot reaches below the ball's centre. A foot whose
lowest point is above the equator of a ball on the ground strikes its upper half and drives it into the ground: the
shared DeepMimic kick's fastest low frame (origin under 0.3 m) has the foot's sole 3 cm above the centre and rising,
and a policy that strikes there launches flat (benchmarks/RESULTS.md). It does not make every kick a lofting one:
that clip's foot rises 7 cm a frame and meets a ball put 10 cm ahead of it above the equator at any frame
(benchmarks/RESULTS.md).

The impact flight is ballistic (gravity, no drag) up to the first touchdown, which is what issue 6's landing
figure compares; after it the ball rolls on, as the simulator's ball does (measured, tests/edit/test_kicked_ball.py): no
bounce (SolverMuJoCo's soft contact does not use restitution), friction turns the sliding landing into rolling at
5/7 of the horizontal speed (a solid sphere: 1 / (1 + I / (m r^2))), and nothing slows it after (no rolling
resistance). A record the simulated ball cannot follow would make the object term fight the physics.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .. import quat
from ..clip import CharacterMotion, Clip, Prop
from ..errors import InputError
from ..kinematics import body_transforms

GRAVITY = 9.81  # m/s^2, -Z


@dataclass(frozen=True)
class KickedBallCfg:
    foot: str = "right_foot"
    """The kicking foot's body."""
    strike_frame: int | None = None
    """Frame of the strike (the ball's last frame at rest); None: for the impact flight the foot's fastest frame
    while its lowest point is below the ball's centre, for the simulated one the frame among those rising through
    the ball's height whose strike sends the ball fastest, lifting it if any does (see the module)."""
    gap_m: float = 0.10
    """Gap between the foot's shapes and the ball at the strike frame, m (the phantom contact)."""
    loft_deg: float | None = None
    """Launch angle above the horizontal, deg; None: the foot's own direction of travel at the strike. Impact flight
    only."""
    min_foot_speed_m_s: float = 1.0
    """A foot slower than this at the strike is not a kick: refused."""
    roll_speed_ratio: float = 5.0 / 7.0
    """Rolling speed after touchdown over the horizontal flight speed (a solid sphere's; a hollow shell's is 3/5)."""
    radius: float = 0.11
    """m (a size 5 football)."""
    mass: float = 0.43
    """kg."""
    friction: float = 0.6
    restitution: float = 0.6
    """The ball's own, written to its USD prop; the simulator ignores it (see `strike_restitution`)."""
    strike_restitution: float = math.exp(-2.0)
    """Restitution of the strike the record is launched with: the simulator's, e^-2 (see the module). Impact
    flight only."""
    flight: str = "simulated"
    """How the recorded flight is made: "simulated", the clip's foot strikes the ball in the training solver
    (`strike_sim`); "impact", launched by a normal impact along the foot's travel or `loft_deg` (`launch_velocity`),
    ballistic, then rolling (`ball_flight`)."""


def foot_velocity(pos: np.ndarray, fps: float) -> np.ndarray:
    """Central-difference velocity [T, 3] (m/s) of positions [T, 3] (one-sided at the ends)."""
    return np.gradient(pos, axis=0) * fps if pos.shape[0] > 1 else np.zeros_like(pos)


def find_strike_frame(foot_pos: np.ndarray, foot_low: np.ndarray, fps: float, cfg: KickedBallCfg) -> int | None:
    """The frame where the foot (origin [T, 3]) moves fastest horizontally while its lowest point (heights [T]) is
    below the centre of a ball on the ground."""
    v = foot_velocity(foot_pos, fps)
    speed = np.where(foot_low < cfg.radius, np.linalg.norm(v[:, :2], axis=1), -1.0)
    speed[-1] = -1.0  # the ball needs a frame to fly in
    f = int(np.argmax(speed))
    return f if speed[f] > 0.0 else None


def launch_velocity(foot_vel: np.ndarray, striking_mass: float, cfg: KickedBallCfg) -> np.ndarray:
    """The ball's velocity right after a normal impact of the striking leg moving at `foot_vel` (see the module)."""
    foot_vel = np.asarray(foot_vel, float)
    e = cfg.strike_restitution
    speed = (1.0 + e) * striking_mass / (striking_mass + cfg.mass) * float(np.linalg.norm(foot_vel))
    d = foot_vel[:2] / np.linalg.norm(foot_vel[:2])
    if cfg.loft_deg is None:  # a foot moving down drives the ball along the ground, not into it
        loft = np.arctan2(max(float(foot_vel[2]), 0.0), float(np.linalg.norm(foot_vel[:2])))
    else:
        loft = np.radians(cfg.loft_deg)
    return speed * np.array([d[0] * np.cos(loft), d[1] * np.cos(loft), np.sin(loft)])


def ball_flight(rest: np.ndarray, launch: int, v0: np.ndarray, frames: int, fps: float,
                roll_speed_ratio: float = 5.0 / 7.0) -> tuple[np.ndarray, int, np.ndarray]:
    """Centres [T, 3]: at rest at `rest` up to frame `launch`, then the ballistic arc to the first touchdown, then
    rolling. Returns (centres, first frame on the ground after the launch or -1, the touchdown point [3])."""
    dt = (np.arange(frames) - launch) / fps
    t_land = 2.0 * v0[2] / GRAVITY
    arc = rest + v0 * dt[:, None] + np.array([0.0, 0.0, -0.5 * GRAVITY]) * (dt ** 2)[:, None]
    touchdown = rest + v0 * t_land * np.array([1.0, 1.0, 0.0])
    rolled = np.maximum(dt - t_land, 0.0)[:, None] * np.array([v0[0], v0[1], 0.0]) * roll_speed_ratio
    pos = np.where((dt <= 0.0)[:, None], rest, np.where((dt >= t_land)[:, None], touchdown + rolled, arc))
    on_ground = np.flatnonzero(dt >= t_land)
    return pos, (int(on_ground[0]) if on_ground.size else -1), touchdown


def lowest_point(motion: CharacterMotion, pos: np.ndarray, rot: np.ndarray, body: int) -> np.ndarray:
    """Height [T] of the lowest point of `body`'s shapes, every frame (world positions [T, B, 3], rotations [T, B, 4]
    x y z w): the NumPy twin of `kernels.ground.shape_lowest_z` (a box by its corners, otherwise the capsule fit's
    ends less its radius)."""
    lows = []
    for s in motion.character.bodies[body].shapes:
        if s.kind == "box":  # its eight corners
            signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
            points, r = np.asarray(s.p0, float) + signs * np.asarray(s.half_extents, float), 0.0
        else:
            p0, p1, r = s.capsule_fit()
            points = np.array([p0, p1])
        world = pos[:, body, None, :] + quat.rotate(rot[:, body, None, :], points[None])
        lows.append(world[..., 2].min(axis=1) - r)
    return np.min(lows, axis=0)


def _gap_to_foot(motion: CharacterMotion, pos: np.ndarray, rot: np.ndarray, frame: int, body: int,
                 centre: np.ndarray, radius: float) -> float:
    """Gap (m) between a ball at `centre` and the foot's shapes at `frame`, by the analysis' distance."""
    from ..analysis.props import sphere_shape_distance_np
    from ..kernels.ground import SHAPE_BOX

    gaps = []
    for s in motion.character.bodies[body].shapes:
        p0, p1, r = s.capsule_fit()
        half = np.zeros(3) if s.half_extents is None else np.asarray(s.half_extents, float)
        gaps.append(float(sphere_shape_distance_np(centre, radius, pos[frame, body], rot[frame, body],
                                                   np.array(SHAPE_BOX if s.kind == "box" else 0), p0, p1,
                                                   np.array(r), half)))
    return min(gaps)


def _ball_at_gap(motion: CharacterMotion, pos: np.ndarray, rot: np.ndarray, frame: int, body: int,
                 direction: np.ndarray, gap: float, radius: float) -> np.ndarray:
    """The centre of a ball on the ground ahead of the foot along `direction` (horizontal unit), `gap` from its
    shapes at `frame`: the gap grows along the foot's direction of travel at slope <= 1 once the ball is past the
    foot, so the fixed-point step converges."""
    centre = np.array([pos[frame, body, 0], pos[frame, body, 1], radius]) + direction * (radius + gap)
    for _ in range(30):
        err = gap - _gap_to_foot(motion, pos, rot, frame, body, centre, radius)
        centre += err * direction
        if abs(err) < 1e-7:
            break
    return centre


def _strike_direction(foot_vel: np.ndarray) -> np.ndarray:
    return np.array([foot_vel[0], foot_vel[1], 0.0]) / np.linalg.norm(foot_vel[:2])


def _simulated_flight(motion: CharacterMotion, pos: np.ndarray, rot: np.ndarray, body: int, frame: int,
                      striking_mass: float, fps: float, cfg: KickedBallCfg,
                      frames: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rest centre [3], centres [T, 3], rotations [T, 4]) of the ball put `gap_m` ahead of the foot at `frame` and
    struck there by the foot moved forward to touch it (`strike_sim.simulate_strike`)."""
    from .strike_sim import simulate_strike

    direction = _strike_direction(foot_velocity(pos[:, body], fps)[frame])
    rest = _ball_at_gap(motion, pos, rot, frame, body, direction, cfg.gap_m, cfg.radius)
    touching = _ball_at_gap(motion, pos, rot, frame, body, direction, 0.0, cfg.radius)
    ball = Prop("Ball", cfg.radius, cfg.mass, rest[None], quat.identity((1,)), cfg.friction, cfg.restitution)
    centres, rotations = simulate_strike(motion.character.bodies[body].shapes, striking_mass, pos[:, body],
                                         rot[:, body], frame, rest - touching, ball, rest, fps, frames=frames)
    return rest, centres, rotations


SEARCH_FRAMES = 15
"""Frames after a candidate strike simulated to rank it (0.5 s at 30 fps: the strike and the start of the flight)."""


def find_simulated_strike_frame(motion: CharacterMotion, pos: np.ndarray, rot: np.ndarray, body: int,
                                low: np.ndarray, striking_mass: float, fps: float, cfg: KickedBallCfg) -> int | None:
    """Of the frames where the foot reaches below the ball's centre while rising or level and moving at least
    `min_foot_speed_m_s`, the one whose simulated strike sends the ball fastest, lifting it if any does (a foot on
    its way down stamps on the ball rather than kicking it); None without such a frame."""
    from ..analysis.props import on_ground

    v = foot_velocity(pos[:, body], fps)
    speed = np.linalg.norm(v[:, :2], axis=1)
    candidates = np.flatnonzero((low < cfg.radius) & (speed >= cfg.min_foot_speed_m_s) & (v[:, 2] >= 0.0))
    ranked = []
    for f in candidates[candidates < motion.frames - 1]:
        end = min(motion.frames, int(f) + SEARCH_FRAMES)
        _, centres, rotations = _simulated_flight(motion, pos, rot, body, int(f), striking_mass, fps, cfg, frames=end)
        ball_speed = float(np.max(np.linalg.norm(np.diff(centres[f:end], axis=0), axis=1))) * fps
        lifted = not on_ground(Prop("Ball", cfg.radius, cfg.mass, centres, rotations))[f:end].all()
        ranked.append((lifted, ball_speed, int(f)))
    return max(ranked)[2] if ranked else None


def add_kicked_ball(clip: Clip, cfg: KickedBallCfg = KickedBallCfg(), character: int = 0,
                    source: str = "<clip>") -> Clip:
    """A copy of `clip` with a ball prop kicked by `cfg.foot` of character `character` (see the module); the kick's
    record (strike frame, gap, launch velocity, landing frame and point) in `meta["kick"]`. Raises InputError
    (naming `source`) for a bad ball or gap, or when the clip has no such foot or no kick."""
    from ..analysis.props import landing_frame, on_ground, touchdown_point

    if not (cfg.radius > 0 and cfg.mass > 0):
        raise InputError(source, f"the ball needs a positive radius and mass (got {cfg.radius}, {cfg.mass})")
    if not 0.0 <= cfg.strike_restitution <= 1.0:
        raise InputError(source, f"the strike restitution must be in [0, 1] (got {cfg.strike_restitution})")
    if not cfg.gap_m >= 0:
        raise InputError(source, f"the foot-to-ball gap must be >= 0 (got {cfg.gap_m})")
    if cfg.flight not in ("simulated", "impact"):
        raise InputError(source, f"the flight is 'simulated' or 'impact' (got {cfg.flight!r})")
    if cfg.flight == "simulated" and cfg.loft_deg is not None:
        raise InputError(source, "a loft angle is only for the impact flight: the simulated strike gives its own")
    motion = clip.characters[character]
    ch = motion.character
    if cfg.foot not in ch.body_names:
        raise InputError(source, f"no body {cfg.foot!r} to kick with (bodies: {', '.join(ch.body_names)})")
    if any(p.name == "Ball" for p in clip.props):
        raise InputError(source, "the clip already has a prop named 'Ball'")
    body = ch.body_index(cfg.foot)
    pos, rot = body_transforms(motion, "cpu")
    foot = pos[:, body]
    striking_mass = float(ch.body_masses[body] + ch.body_masses[ch.parents[body]])
    frame = cfg.strike_frame
    if frame is None:
        low = lowest_point(motion, pos, rot, body)
        frame = (find_simulated_strike_frame(motion, pos, rot, body, low, striking_mass, clip.fps, cfg)
                 if cfg.flight == "simulated" else None)
        frame = find_strike_frame(foot, low, clip.fps, cfg) if frame is None else frame
    if frame is None:
        raise InputError(source, f"{cfg.foot} never reaches below the centre of a ball on the ground "
                                 f"({cfg.radius:g} m): no kick to put a ball in")
    if not 0 <= frame < clip.frames - 1:
        raise InputError(source, f"strike frame {frame} outside the clip's frames 0..{clip.frames - 2}")
    v_foot = foot_velocity(foot, clip.fps)[frame]
    if np.linalg.norm(v_foot[:2]) < cfg.min_foot_speed_m_s:
        raise InputError(source, f"{cfg.foot} moves at {np.linalg.norm(v_foot[:2]):.2f} m/s at frame {frame}, "
                                 f"slower than a kick ({cfg.min_foot_speed_m_s:g} m/s)")
    if cfg.flight == "simulated":
        centre, centres, rotations = _simulated_flight(motion, pos, rot, body, frame, striking_mass, clip.fps, cfg)
        steps = np.diff(centres[frame:], axis=0) * clip.fps
        v0 = steps[min(1, len(steps) - 1)]  # the launch: the first whole frame after the strike's
        peak = float(np.max(np.linalg.norm(steps, axis=1)))  # a follow-through can push the ball on
    else:
        centre = _ball_at_gap(motion, pos, rot, frame, body, _strike_direction(v_foot), cfg.gap_m, cfg.radius)
        v0 = launch_velocity(v_foot, striking_mass, cfg)
        peak = float(np.linalg.norm(v0))
        centres, landed, touchdown = ball_flight(centre, frame, v0, clip.frames, clip.fps, cfg.roll_speed_ratio)
        rotations = quat.identity((clip.frames,))
    prop = Prop("Ball", cfg.radius, cfg.mass, centres, rotations, cfg.friction, cfg.restitution)
    if cfg.flight == "simulated":  # the analysis' own landing, on the simulated path
        landed = landing_frame(prop, frame)
        touchdown = touchdown_point(prop, landed, clip.fps, gravity=GRAVITY)
    airborne = not on_ground(prop)[frame:].all()
    out = clip.copy()
    out.props = list(out.props) + [prop]
    out.meta = dict(out.meta)
    out.meta["kick"] = {"launch_frame": frame, "foot": cfg.foot, "character": motion.name, "foot_gap_m": cfg.gap_m,
                        "flight": cfg.flight, "airborne": airborne,
                        "foot_velocity_m_s": [round(float(x), 4) for x in v_foot],
                        "striking_mass_kg": round(striking_mass, 3),
                        "launch_velocity_m_s": [round(float(x), 4) for x in v0],
                        "peak_speed_m_s": round(peak, 4),
                        "ball_rest_m": centre.tolist(), "landing_frame": landed,
                        "landing_point_m": np.asarray(touchdown, float).tolist(), "config": asdict(cfg)}
    artifacts = dict(out.meta.get("artifacts", {}))
    artifacts["phantom_contact"] = {"prop": "Ball", "frames": [frame], "gap_m": cfg.gap_m}
    out.meta["artifacts"] = artifacts
    out.source = out.source or source
    return out.validate()
