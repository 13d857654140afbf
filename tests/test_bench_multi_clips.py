"""The composed two-character clips of benchmarks/bench_multi.py carry the penetration their docstring says."""

import sys
from pathlib import Path

import numpy as np

from conftest import DEEPMIMIC, needs_shared
from warpclean.analysis.artifacts import analyze

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_multi import make_clips  # noqa: E402


@needs_shared(DEEPMIMIC)
def test_cross_near_puts_shoulder_into_shoulder_with_the_torsos_clear():
    (name, clip, clean), = make_clips(["cross_near"])
    assert name == "cross_near" and clean is clip and len(clip.characters) == 2
    report = analyze(clip, device="cpu")
    inter = np.asarray(report.inter_penetration_m)
    worst = int(inter.argmax())
    assert 0.06 < inter[worst] < 0.10  # the left upper arms, ~8 cm into each other as they pass
    pair = report.pair_name(report.inter_worst_pair[worst])
    assert all("arm" in body or "hand" in body for body in pair[1::2])
    assert inter[0] == 0.0 and inter[-1] == 0.0  # apart at both ends
