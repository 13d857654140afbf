"""The termination's slack spread in time (TerminationCfg.slack_speed): a cone dilation of rho, checked against a
float64 brute-force max over all frames, and wired into the reference the kernels read."""
import numpy as np
import pytest

from warpclean.demos.duo import make_duo_clip
from warpclean.env.reference import build_reference, spread_penetration


def _cone_reference(rho: np.ndarray, drop: float) -> np.ndarray:
    t = np.arange(rho.shape[-1])
    cone = rho[..., None, :] - drop * np.abs(t[:, None] - t[None, :])  # [..., t, u]
    return cone.max(axis=-1)


@pytest.mark.parametrize("seed", range(5))
def test_spread_matches_brute_force_cone(seed):
    rng = np.random.default_rng(seed)
    rho = rng.random((3, 57)) * (rng.random((3, 57)) < 0.2) * 0.1  # sparse penetrations, as in real clips
    drop = float(rng.uniform(0.001, 0.03))
    out = spread_penetration(rho, drop)
    np.testing.assert_allclose(out, _cone_reference(rho, drop), atol=1e-12)
    assert (out >= rho).all()


def test_spread_off_keeps_rho():
    rho = np.array([[0.0, 0.1, 0.0, 0.0]])
    np.testing.assert_array_equal(spread_penetration(rho, 0.0), rho)
    np.testing.assert_allclose(spread_penetration(rho, 0.04), [[0.06, 0.1, 0.06, 0.02]])


def test_reference_kernels_see_the_spread_slack_and_host_keeps_raw_rho():
    clip = make_duo_clip()
    plain = build_reference(clip, 30.0, "cpu")
    spread = build_reference(clip, 30.0, "cpu", slack_speed=1.5, kappa=3.0)
    np.testing.assert_array_equal(spread.rho_host, plain.rho_host)
    expect = spread_penetration(plain.rho_host, 1.5 / (3.0 * 30.0))
    got = spread.rho.numpy().reshape(plain.rho_host.shape)
    np.testing.assert_allclose(got, expect, atol=1e-6)
    last = int(np.flatnonzero(plain.rho_host.max(axis=0) > 1e-3).max())
    assert got[:, last + 1].max() > plain.rho_host[:, last + 1].max() + 0.01  # the slack fades, not drops
    np.testing.assert_allclose(plain.rho.numpy().reshape(plain.rho_host.shape), plain.rho_host, atol=1e-6)
