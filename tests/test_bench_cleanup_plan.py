"""bench_cleanup's plan: the issue's eight runs by default, single artifacts for any clip on request."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from bench_cleanup import ALL, every_run, plan  # noqa: E402


def test_default_plan_is_the_issues_eight_runs():
    names = [r[0] for r in plan(["walk", "run", "jump", "kick"], "both")]
    assert names == ["walk_all", "run_all", "jump_all", "kick_all", "walk_arm", "walk_slide", "walk_smooth_root",
                     "walk_float"]


def test_single_artifacts_for_any_clip():
    runs = plan(["jump"], "single")
    assert [r[0] for r in runs] == ["jump_arm", "jump_slide", "jump_smooth_root", "jump_float"]
    assert [r[2] for r in runs] == [{k: v} for k, v in ALL.items()]
    assert plan(["jump"], "both") == [("jump_all", "jump", ALL)]


def test_extra_faults_by_name_only():
    names = [r[0] for r in every_run(["walk"])]
    assert names[-2:] == ["walk_sink", "walk_pop"] and dict(every_run(["walk"])[-1][2]) == {"pop_m": 0.5}
    assert "walk_pop" not in [r[0] for r in plan(["walk"], "both")]
