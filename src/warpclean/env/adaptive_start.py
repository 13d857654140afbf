"""Adaptive reference state initialisation: start episodes where they fail (BeyondMimic, Liao et al. 2025, III-F).

Per control frame, an exponential moving average of how many episodes failed there; the start distribution is a
mix of the base one (uniform over the valid start frames, or the re-clean's key weights) and the failure counts
spread back over a run-up window (a start shortly before the failure frame lets the policy meet the hard moment in
its natural state). Torch on the env's device, a few small tensors per step.
"""

from __future__ import annotations

import torch

from .config import StartCfg


def lookback_kernel(lookback_frames: int) -> torch.Tensor:
    """[K] weights of a start i frames before a failure, i = 0..K-1: exp(-3 i / K)."""
    k = max(int(lookback_frames), 1)
    return torch.exp(-3.0 * torch.arange(k, dtype=torch.float64) / k)


def spread_back(failures: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
    """out[f] = sum_i kernel[i] * failures[f + i] (failures past the last frame count as zero)."""
    f, k = failures.numel(), kernel.numel()
    padded = torch.cat([failures, failures.new_zeros(k - 1)])
    return torch.nn.functional.conv1d(padded.view(1, 1, -1), kernel.to(failures).view(1, 1, -1)).view(f)


def start_distribution(base: torch.Tensor, failures: torch.Tensor, start_frames: torch.Tensor, kernel: torch.Tensor,
                       uniform_share: float) -> torch.Tensor:
    """Probability of each valid start frame [S]: uniform_share * base + (1 - uniform_share) * the failure counts
    [F] spread back by `kernel`, restricted to `start_frames` and normalised (base alone while nothing failed)."""
    adaptive = spread_back(failures, kernel)[start_frames]
    total = adaptive.sum()
    mixed = uniform_share * base + (1.0 - uniform_share) * adaptive / total.clamp_min(1e-300)
    return torch.where(total > 0, mixed, base)  # no host sync: this runs at every reset on the GPU


class AdaptiveStart:
    """Failure statistics of one env and the start distribution they give."""

    def __init__(self, cfg: StartCfg, num_frames: int, fps: float, start_frames: torch.Tensor,
                 base_prob: torch.Tensor | None, device):
        self.cfg = cfg
        self.start_frames = start_frames
        n = start_frames.numel()
        self.base = (base_prob if base_prob is not None else torch.full((n,), 1.0 / n)).to(device, torch.float64)
        self.failures = torch.zeros(num_frames, dtype=torch.float64, device=device)
        self.kernel = lookback_kernel(round(cfg.lookback_s * fps)).to(device)
        self.decay = 1.0 / max(cfg.failure_horizon_steps, 1.0)

    def record(self, failed_frames: torch.Tensor) -> None:
        """One env step: the frames at which episodes failed in it (any number, possibly none)."""
        counts = torch.bincount(failed_frames.long().clamp(0, self.failures.numel() - 1),
                                minlength=self.failures.numel()).to(self.failures)
        self.failures.mul_(1.0 - self.decay).add_(counts, alpha=self.decay)

    def probabilities(self) -> torch.Tensor:
        return start_distribution(self.base, self.failures, self.start_frames, self.kernel, self.cfg.uniform_share)
