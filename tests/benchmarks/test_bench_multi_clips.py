"""The composed two-character clips of benchmarks/bench_multi.py carry the penetration their docstring says."""

import sys
from pathlib import Path

import numpy as np

from conftest import DEEPMIMIC, needs_shared
from warpclean.analysis.artifacts import analyze

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from bench_multi import learning_curve, make_clips  # noqa: E402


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


def test_learning_curve_reports_the_best_reach_by_each_mark():
    evs = [{"train_seconds": 300.0, "lost_at_step": 12}, {"train_seconds": 590.0, "lost_at_step": 30},
           {"train_seconds": 700.0, "lost_at_step": 25}, {"train_seconds": 1300.0, "lost_at_step": None},
           {"train_seconds": 1500.0, "lost_at_step": 31}, {"train_seconds": 1900.0, "lost_at_step": None}]
    curve = learning_curve(evs, marks_minutes=(5, 10, 20, 30, 40))
    # 5 min: only the first playback; 10: the best of the first two, not the worse later one; 30: one played whole
    # even though a later one lost it; 40 min is past the training (31.7 min), so it is not reported
    assert curve == {"5": 12, "10": 30, "20": 30, "30": "whole"}
    # training that ended at 11.7 min: the 20-min mark is more than a minute past it, left out
    assert learning_curve(evs[:3], marks_minutes=(10, 20)) == {"10": 30}
    assert learning_curve([]) == {}
