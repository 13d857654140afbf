"""Shared fixtures: the Warp device(s) to test on, and where ../shared/ lies."""

from __future__ import annotations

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


def _devices() -> list[str]:
    devs = ["cpu"]
    if wp.is_cuda_available():
        devs.append("cuda:0")
    return devs


@pytest.fixture(params=_devices())
def device(request) -> str:
    return request.param


def needs_shared(path: Path):
    return pytest.mark.skipif(not path.exists(), reason=f"{path} not present")
