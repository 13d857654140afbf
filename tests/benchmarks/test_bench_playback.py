"""benchmarks/bench_playback.py: the shipped demo policy played on a few MuJoCo C worlds and on the env's one-world
copy, the two records within float rounding of each other, written as the bench's JSON."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # the whole module: one benchmark run in a subprocess

ROOT = Path(__file__).resolve().parents[2]


def test_bench_playback_writes_both_playbacks_and_their_gap(tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_playback.py"), "--num-envs", "3",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    result = json.loads((tmp_path / "playback_cpu_mujoco_c.json").read_text())
    assert result["steps"] == 120 and result["num_envs"] == 3
    assert set(result["playback_s"]) == {"all_worlds", "one_world"} and min(result["playback_s"].values()) > 0
    assert len(result["max_gap_m_per_second"]) == 4 and max(result["max_gap_m_per_second"]) < 1e-4
    # the shipped policy plays the demo whole either way (its relaxed error stays far under 0.5 m)
    assert max(result["max_relaxed_error_m"].values()) < 0.2
