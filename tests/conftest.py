"""Shared fixtures: the Warp device(s) to test on, where ../shared/ lies, and a config CPU tests train in seconds."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import pytest

os.environ.setdefault("WARP_CACHE_PATH", str(Path(__file__).resolve().parents[1] / ".warp_cache"))

import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
DEEPMIMIC = SHARED / "data" / "motions" / "deepmimic"
CMU_BVH = SHARED / "data" / "motions" / "cmu" / "01_01.bvh"
HUMANOID_MJCF = SHARED / "data" / "characters" / "humanoid.xml"


def tiny_config(iterations: int = 1, hidden_dims: tuple[int, ...] = (64, 64), **fields):
    """A CleanConfig a CPU test trains in seconds: `iterations` PPO iterations (no time limit), 2 worlds, rollouts of
    4 steps, small networks; `fields` are CleanConfig fields over that."""
    from warpclean.train.config import CleanConfig

    cfg = CleanConfig(**{"device": "cpu", "max_iterations": iterations, "max_minutes": None, **fields})
    cfg.env.num_envs, cfg.ppo.num_steps_per_env, cfg.ppo.hidden_dims = 2, 4, hidden_dims
    return cfg


def _devices() -> list[str]:
    devs = ["cpu"]
    if wp.is_cuda_available():
        devs.append("cuda:0")
    return devs


@pytest.fixture(params=_devices())
def device(request) -> str:
    return request.param


# WARPCLEAN_REQUIRE_SHARED=1: a test that reads ../shared/ fails where the file is missing instead of skipping (a
# machine that has shared/ must not pass a test suite that quietly skipped its real-data tests)
REQUIRE_SHARED = os.environ.get("WARPCLEAN_REQUIRE_SHARED") == "1"


def skip_without_shared(path: Path) -> None:
    """Inside a test or fixture: skip when `path` (under ../shared/) is missing, or fail with REQUIRE_SHARED."""
    if not path.exists():
        (pytest.fail if REQUIRE_SHARED else pytest.skip)(f"{path} not present")


def needs_shared(path: Path):
    """Decorator: the test skips when `path` is missing, or fails with REQUIRE_SHARED."""
    if path.exists():
        return lambda test: test
    if REQUIRE_SHARED:
        def failing(test):
            @functools.wraps(test)
            def missing(*args, **kwargs):
                pytest.fail(f"{path} not present (WARPCLEAN_REQUIRE_SHARED=1)")
            return missing
        return failing
    return pytest.mark.skipif(True, reason=f"{path} not present")


@pytest.fixture(autouse=True)
def _private_cache(monkeypatch, tmp_path_factory):
    """warpclean's cache (characters a clip carries, `io.clip_character`) in the run's temporary folder."""
    monkeypatch.setenv("WARPCLEAN_CACHE", str(tmp_path_factory.getbasetemp() / "warpclean_cache"))
