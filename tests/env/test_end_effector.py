"""The end-effector reward kernel against a float64 NumPy reference."""

import numpy as np
import pytest
import warp as wp

from warpclean import HUMANOID
from warpclean.kernels import end_effector

EFFECTORS = [HUMANOID.body_index(n) for n in HUMANOID.foot_bodies + HUMANOID.hand_bodies]


def end_effector_ref(pos, ref_pos, ref_index, frame, rho, frames, kappa, w, k):
    row = ref_index * frames + np.clip(frame, 0, frames - 1)
    err = np.zeros(pos.shape[0])
    for b in EFFECTORS:
        rel = (pos[:, b] - pos[:, 0]) - (ref_pos[row, b] - ref_pos[row, 0])
        err += np.maximum(np.linalg.norm(rel, axis=1) - kappa * rho[row], 0.0) ** 2
    term = np.exp(-k * err)
    return w * term, term


def _launch(pos, ref_pos, ref_index, frame, rho, frames, kappa, w, k, device, base=0.0):
    v3 = lambda x: wp.array(np.asarray(x, np.float32), dtype=wp.vec3, device=device)  # noqa: E731
    i32 = lambda x: wp.array(np.asarray(x, np.int32), dtype=wp.int32, device=device)  # noqa: E731
    a = pos.shape[0]
    reward = wp.array(np.full(a, base, np.float32), dtype=float, device=device)
    term = wp.zeros(a, dtype=float, device=device)
    wp.launch(end_effector.end_effector_reward, dim=a,
              inputs=[v3(pos), v3(ref_pos), i32(ref_index), i32(frame),
                      wp.array(np.asarray(rho, np.float32), dtype=float, device=device), i32(EFFECTORS), kappa,
                      frames, w, k],
              outputs=[reward, term], device=device)
    return reward.numpy(), term.numpy()


def test_end_effector_matches_numpy(device):
    rng = np.random.default_rng(11)
    a, nb, m, frames = 80, HUMANOID.body_count, 2, 9
    ref_pos = rng.normal(scale=0.5, size=(m * frames, nb, 3))
    ref_index = rng.integers(0, m, size=a)
    frame = rng.integers(-2, frames + 3, size=a)  # out-of-range frames are clamped
    row = ref_index * frames + np.clip(frame, 0, frames - 1)
    pos = ref_pos[row] + rng.normal(scale=0.025, size=(a, nb, 3))
    rho = rng.uniform(0.0, 0.03, size=m * frames)
    rho[::3] = 0.0
    reward, term = _launch(pos, ref_pos, ref_index, frame, rho, frames, 3.0, 0.15, 40.0, device, base=0.5)
    want_r, want_t = end_effector_ref(pos, ref_pos, ref_index, frame, rho, frames, 3.0, 0.15, 40.0)
    assert want_t.min() < 0.9 < want_t.max()  # the errors are in the term's useful range
    np.testing.assert_allclose(term, want_t, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(reward, 0.5 + want_r, rtol=1e-4, atol=1e-6)


def test_a_floating_reference_costs_nothing(device):
    """The whole reference 5 cm up (a float artifact) leaves the root-relative effectors where they were; a foot
    lifted less than the reference lifts it is what the term sees."""
    rng = np.random.default_rng(2)
    nb = HUMANOID.body_count
    sim = rng.normal(scale=0.4, size=(2, nb, 3))
    ref = sim.copy()
    ref[:, :, 2] += 0.05
    foot = HUMANOID.body_index(HUMANOID.foot_bodies[0])
    sim[1, foot, 2] -= 0.065  # the simulated swing foot 6.5 cm lower than the reference's, relative to the root
    _, term = _launch(sim, ref, [0, 1], [0, 0], np.zeros(2), 1, 3.0, 0.15, 40.0, device)
    assert term[0] == pytest.approx(1.0)
    assert term[1] == pytest.approx(np.exp(-40.0 * 0.065 ** 2), rel=1e-4)
