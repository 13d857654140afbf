"""The simulated strike that records a kicked ball's flight: the striker's mass and velocity, the phantom gap's
shift, where on the ball the foot meets it, and the strike frame it picks on the shared DeepMimic kick."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DEEPMIMIC, needs_shared

from warpclean import quat
from warpclean.character import Shape
from warpclean.clip import Prop
from warpclean.edit.kicked_ball import KickedBallCfg, add_kicked_ball, launch_velocity
from warpclean.edit.strike_sim import path_pose, simulate_strike

FPS, FRAMES, STRIKE, MASS = 30.0, 16, 5, 4.0
BOX = Shape("foot", "box", (0.0, 0.0, 0.0), radius=0.05, half_extents=(0.09, 0.045, 0.03))
BALL = KickedBallCfg()


def _ball(rest):
    return Prop("Ball", BALL.radius, BALL.mass, np.asarray(rest, float)[None], quat.identity((1,)), BALL.friction,
                BALL.restitution)


def _level_path(speed, z, x_at_strike):
    """A box moving along +X at `speed`, its centre at height `z`, at `x_at_strike` at the strike frame."""
    t = (np.arange(FRAMES) - STRIKE) / FPS
    pos = np.stack([x_at_strike + speed * t, np.zeros(FRAMES), np.full(FRAMES, z)], axis=1)
    return pos, quat.identity((FRAMES,))


def _speeds(centres):
    return np.linalg.norm(np.diff(centres, axis=0), axis=1) * FPS


def test_path_pose_interpolates_between_frames():
    pos = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0], [1.0, 2.0, 4.0]])
    rot = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.5, 1.0]))
    p, q = path_pose(pos, -rot, 1.25)  # the sign of a quaternion is no rotation
    np.testing.assert_allclose(p, [1.0, 2.0, 1.0])
    assert quat.angle(quat.mul(q, quat.conj(rot[1]))) == pytest.approx(0.125, abs=1e-3)


def test_head_on_strike_launches_as_the_impact_model():
    """The box at ball-centre height, touching the ball at the strike frame, moving at 3 m/s, let go after that
    frame: the ball leaves along +X at the speed a normal impact of a 4 kg striker with the simulator's restitution
    gives (within the measured 0.11-0.14 and the ground's friction), and rests until the strike. Kept on its path
    for the follow-through, the box catches the ball again once the ground's friction has slowed it to rolling
    (5/7): the ball ends faster than the box."""
    rest = np.array([0.09 + BALL.radius, 0.0, BALL.radius])
    pos, rot = _level_path(3.0, BALL.radius, 0.0)
    alone, rotations = simulate_strike([BOX], MASS, pos, rot, STRIKE, np.zeros(3), _ball(rest), rest, FPS, window=1)
    assert alone.shape == (FRAMES, 3) and rotations.shape == (FRAMES, 4)
    np.testing.assert_array_equal(alone[:STRIKE + 1], np.repeat(rest[None], STRIKE + 1, axis=0))
    expected = launch_velocity(np.array([3.0, 0.0, 0.0]), MASS, BALL)[0]
    assert 0.85 * expected < _speeds(alone[STRIKE:]).max() < 1.05 * expected
    assert _speeds(alone)[-1] < 0.85 * expected  # rolling
    travel = alone[-1] - rest
    assert travel[0] > 0.3 and abs(travel[1]) < 0.01 * travel[0]
    assert np.max(alone[:, 2]) - BALL.radius < 0.01  # struck at its equator: along the ground
    followed, _ = simulate_strike([BOX], MASS, pos, rot, STRIKE, np.zeros(3), _ball(rest), rest, FPS)
    assert _speeds(followed)[-1] > 3.0


def test_the_phantom_gap_shift_strikes_the_same_ball():
    """A path that stops 10 cm short of the ball at the strike, shifted 10 cm forward, strikes it as the touching
    path does; unshifted, and stopping there, it never touches it."""
    rest = np.array([0.09 + BALL.radius, 0.0, BALL.radius])
    pos, rot = _level_path(3.0, BALL.radius, 0.0)
    touching, _ = simulate_strike([BOX], MASS, pos, rot, STRIKE, np.zeros(3), _ball(rest), rest, FPS)
    short = pos - np.array([0.10, 0.0, 0.0])
    shifted, _ = simulate_strike([BOX], MASS, short, rot, STRIKE, np.array([0.10, 0.0, 0.0]), _ball(rest), rest, FPS)
    np.testing.assert_allclose(shifted, touching, atol=1e-5)
    stopping = short.copy()
    stopping[STRIKE:] = stopping[STRIKE]
    missed, _ = simulate_strike([BOX], MASS, stopping, rot, STRIKE, np.zeros(3), _ball(rest), rest, FPS)
    assert np.abs(missed - rest).max() < 1e-3


def test_under_the_equator_lifts_over_it_drives_along_the_ground():
    """The same 3 m/s box meets the ball with its top below the ball's centre (rising at 1 m/s): the ball leaves the
    ground; with its bottom above the centre: the ball is pushed along the ground, never 1 cm up."""
    rest = np.array([0.09 + BALL.radius - 0.01, 0.0, BALL.radius])
    t = (np.arange(FRAMES) - STRIKE) / FPS
    low, rot = _level_path(3.0, BALL.radius - 0.045, 0.0)
    low[:, 2] += 1.0 * t
    lifted, _ = simulate_strike([BOX], MASS, low, rot, STRIKE, np.zeros(3), _ball(rest), rest, FPS)
    assert np.max(lifted[:, 2]) - BALL.radius > 0.01
    high, rot = _level_path(3.0, BALL.radius + 0.04, 0.0)
    rest_high = np.array([0.09 + 0.07, 0.0, BALL.radius])  # within reach of the box's lower edge
    driven, _ = simulate_strike([BOX], MASS, high, rot, STRIKE, np.zeros(3), _ball(rest_high), rest_high, FPS)
    assert np.linalg.norm(driven[-1] - rest_high) > 0.1
    assert np.max(driven[:, 2]) - BALL.radius < 0.01


@pytest.mark.slow
@needs_shared(DEEPMIMIC / "humanoid3d_kick.txt")
def test_deepmimic_kick_is_struck_rising_and_lifted():
    """On the shared DeepMimic kick the simulated record strikes where the foot rises through the ball's height and
    lifts the ball; the fastest frame there (the impact flight's) meets the ball above its equator and does not."""
    from warpclean.io.deepmimic import load_deepmimic

    clip = load_deepmimic(DEEPMIMIC / "humanoid3d_kick.txt")
    sim = add_kicked_ball(clip, KickedBallCfg())
    k = sim.meta["kick"]
    assert k["flight"] == "simulated" and k["airborne"]
    assert k["foot_velocity_m_s"][2] > 0.0 and k["landing_frame"] > k["launch_frame"] + 1
    ball = sim.props[0].pos_w
    np.testing.assert_array_equal(ball[:k["launch_frame"] + 1], np.repeat(ball[:1], k["launch_frame"] + 1, axis=0))
    impact_frame = add_kicked_ball(clip, KickedBallCfg(flight="impact")).meta["kick"]["launch_frame"]
    assert impact_frame != k["launch_frame"]
    flat = add_kicked_ball(clip, KickedBallCfg(strike_frame=impact_frame)).meta["kick"]
    assert not flat["airborne"]
