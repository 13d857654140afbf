"""benchmarks/reclean_skate.py: per foot, the stance runs and the sliding frames the skate ratio counts."""

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from reclean_skate import per_foot  # noqa: E402


def _report():
    stance = np.zeros((6, 2), bool)
    stance[0:5, 0] = True
    stance[3:6, 1] = True
    measured = np.zeros((6, 2), bool)  # the stance frames the skate figures measure (ends trimmed)
    measured[1:4, 0] = True
    measured[4, 1] = True
    speed = np.full((6, 2), 0.5)  # fast everywhere...
    speed[2, 0] = 0.1  # ...but here, below the skate speed
    speed[4, 1] = 0.2  # exactly the skate speed: not faster
    return SimpleNamespace(foot_stance=stance, foot_skate_frames=measured, foot_speed_m_s=speed, skate_speed_m_s=0.2,
                           foot_names=[("A", "left_foot"), ("A", "right_foot")])


def test_sliding_frames_are_the_measured_stance_frames_faster_than_the_skate_speed():
    left, right = per_foot(_report())
    assert left == {"foot": "A/left_foot", "stance_runs": [[0, 5]], "sliding_frames": [1, 3]}  # 0: not measured
    assert right == {"foot": "A/right_foot", "stance_runs": [[3, 6]], "sliding_frames": []}
    assert per_foot(_report(), sliding_m_s=0.05)[0]["sliding_frames"] == [1, 2, 3]

