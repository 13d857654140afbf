"""bench_cleanup: the issue's eight runs by default, single artifacts for any clip on request, the table's worst frame."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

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


def test_markdown_names_the_worst_frame_of_the_refined_clip():
    from bench_cleanup import markdown

    row = {"run": "run_all", "seconds": 4.0, "frames": 121, "wall_minutes": 7.4, "train_minutes": 6.4,
           "iterations": 370, "cold_start_s": 9.0, "whole_clip_played": True, "lost_at_frame": None,
           "before": {"self_penetration_max_m": 0.05, "foot_skate_m_s": None},
           "after": {"self_penetration_max_m": 0.0202, "foot_skate_m_s": 0.6, "ground_penetration_mm": 4.3,
                     "floating_mm": 19.0, "floating_unsupported_mm": 1.7},
           "clean": {"foot_skate_m_s": 0.22, "floating_mm": 24.0, "floating_unsupported_mm": 0.8},
           "mpjpe_refined_m": {"root_relative_m": 0.07, "global_m": 0.106},
           "self_penetration_worst_frame_after": 120}
    assert "| 5.0 / 2.0 (frame 120 of 121) |" in markdown([row], "h")
    row["after"] = dict(row["after"], self_penetration_max_m=0.0)
    assert "| 5.0 / 0.0 |" in markdown([row], "h")  # nothing penetrates: no frame to name
    del row["self_penetration_worst_frame_after"]  # an older row, without the worst frame
    assert "| 5.0 / 0.0 |" in markdown([row], "h")
