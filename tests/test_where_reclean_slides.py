"""benchmarks/where_reclean_slides.py names the sliding stance frames the skate ratio counts, and the blend windows
as runs of frames."""

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from where_reclean_slides import runs, sliding  # noqa: E402


def test_sliding_counts_only_the_measured_stance_frames_faster_than_the_skate_speed():
    measured = np.zeros((6, 2), bool)
    measured[1:4, 0] = True  # foot 0's stance, trimmed
    measured[4, 1] = True
    speed = np.full((6, 2), 0.5)  # fast everywhere...
    speed[2, 0] = 0.1  # ...but here, below the skate speed
    speed[4, 1] = 0.2  # exactly the skate speed: not faster
    report = SimpleNamespace(foot_skate_frames=measured, foot_speed_m_s=speed, skate_speed_m_s=0.2,
                             foot_names=[("A", "left_foot"), ("A", "right_foot")])
    assert sliding(report) == [(1, "A/left_foot"), (3, "A/left_foot")]  # frame 0 / 5: fast but not measured


def test_runs_of_a_mask():
    assert runs(np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], bool)) == [(1, 2), (5, 5), (7, 9)]
    assert runs(np.zeros(4, bool)) == []
