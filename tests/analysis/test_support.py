"""Where a clip floats (analysis.support): the centre of mass against a float64 shape-by-shape sum, the acceleration
of exact parabolas, unsupported height on ballistic, held-up and grounded tracks, and the slack it adds to the
reference the termination and reward kernels read (TerminationCfg.float_slack)."""
import numpy as np
import pytest

from warpclean import quat
from warpclean.analysis.support import GRAVITY, centre_of_mass, unsupported_height, vertical_acceleration
from warpclean.character import HUMANOID
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.env.reference import build_reference


def _com_reference(pos, rot, character):
    total, acc = 0.0, np.zeros(pos.shape[:-2] + (3,))
    for b, body in enumerate(character.bodies):
        r = quat.to_matrix(rot[..., b, :])
        for s in body.shapes:
            centre = np.asarray(s.p0, float) if s.p1 is None else 0.5 * (np.asarray(s.p0, float) + s.p1)
            acc += s.mass * (pos[..., b, :] + np.einsum("...ij,j->...i", r, centre))
            total += s.mass
    return acc / total


@pytest.mark.parametrize("seed", range(3))
def test_centre_of_mass_matches_shape_sum(seed):
    rng = np.random.default_rng(seed)
    n = HUMANOID.body_count
    pos = rng.normal(size=(5, n, 3))
    rot = quat.normalize(rng.normal(size=(5, n, 4)))
    np.testing.assert_allclose(centre_of_mass(pos, rot, HUMANOID), _com_reference(pos, rot, HUMANOID), atol=1e-12)


@pytest.mark.parametrize("fps", [30.0, 60.0, 120.0])
def test_vertical_acceleration_of_a_parabola(fps):
    t = np.arange(40) / fps
    z = 1.0 + 2.5 * t - 0.5 * GRAVITY * t**2
    np.testing.assert_allclose(vertical_acceleration(z, fps), -GRAVITY, atol=1e-6)  # ends included
    assert vertical_acceleration(z[:2], fps).shape == (2,)


def test_unsupported_height_ballistic_held_and_grounded():
    fps, f = 30.0, 12
    t = np.arange(f) / fps  # 0.4 s in the air
    flight = 0.9 + 2.0 * t - 0.5 * GRAVITY * t**2  # a real flight: its lowest point is high, nothing holds it
    lowest = flight - 0.8
    assert (lowest > 0.05).all()
    np.testing.assert_array_equal(unsupported_height(lowest, flight, fps), 0.0)
    held = np.full(f, 0.95)  # the same height held still: floating
    np.testing.assert_allclose(unsupported_height(np.full(f, 0.12), held, fps), 0.12 - 0.005)
    grounded = unsupported_height(np.full(f, 0.002), held, fps)
    np.testing.assert_array_equal(grounded, 0.0)
    with pytest.raises(ValueError):
        unsupported_height(np.zeros(4), np.zeros(5), fps)


def test_float_slack_adds_the_floating_height_to_the_kernels_slack():
    def added(float_height):
        clip = make_demo_clip(DemoConfig(seconds=2.0, float_height=float_height, arm_into_chest=False))
        plain = build_reference(clip, 30.0, "cpu")
        slack = build_reference(clip, 30.0, "cpu", kappa=3.0, float_slack=1.0)
        np.testing.assert_array_equal(slack.rho_host, plain.rho_host)  # the reference's own rho is untouched
        return 3.0 * (slack.rho.numpy() - plain.rho.numpy())

    floating, grounded = added(0.10), added(0.0)
    mid = floating.argmax()
    assert 0.08 < floating[mid] < 0.11  # the authored float, less the tolerance
    assert grounded[mid] < 0.02  # the same frame on the ground gets (almost) nothing
    with pytest.raises(ValueError, match="kappa"):
        build_reference(make_demo_clip(DemoConfig(seconds=2.0)), 30.0, "cpu", kappa=0.0, float_slack=1.0)


def _hop(clip, start_s: float, flight_s: float):
    """The clip with its whole body thrown up on a ballistic arc of flight_s from start_s (a hop without legs)."""
    out = clip.copy()
    t = np.arange(clip.frames) / clip.fps - start_s
    inside = (t > 0) & (t < flight_s)
    arc = np.where(inside, 0.5 * GRAVITY * t * (flight_s - t), 0.0)
    out.characters[0].root_pos_w = out.characters[0].root_pos_w + arc[:, None] * np.array([0.0, 0.0, 1.0])
    return out


def test_analysis_floating_held_up_leaves_a_flight_out():
    from warpclean.analysis.artifacts import analyze

    ground = make_demo_clip(DemoConfig(seconds=2.0, float_height=0.0, arm_into_chest=False, slide_distance=0.0))
    hop = analyze(_hop(ground, 0.6, 0.4), device="cpu").summary
    lifted = ground.copy()
    lifted.characters[0].root_pos_w = lifted.characters[0].root_pos_w + np.array([0.0, 0.0, 0.08])
    held = analyze(lifted, device="cpu")
    assert hop.floating_mm > 20.0  # PhysDiff's floating counts the 0.2-m flight
    assert hop.floating_unsupported_mm < 0.15 * hop.floating_mm  # the held-up figure does not
    assert held.summary.floating_unsupported_mm == pytest.approx(held.summary.floating_mm, rel=0.05)
    assert held.summary.floating_unsupported_mm > 60.0
    assert held.unsupported_height_m.shape == held.lowest_point_m.shape
