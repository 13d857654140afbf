"""bench_suite: the suite's runs, its relative figures and checks on a hand-made case, the table's stale rows, and
one run end to end on the CPU (one clip, two iterations)."""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import bench_suite as bs  # noqa: E402
from conftest import DEEPMIMIC, needs_shared  # noqa: E402


def summary(pen=0.0, ground=0.0, held=0.0, skate=0.1, chatter=0, jitter=1.0):
    return {"self_penetration_max_m": pen, "ground_penetration_mm": ground, "floating_unsupported_mm": held,
            "foot_skate_m_s": skate, "foot_chatter_frames": chatter, "jitter_m_s2": jitter}


def test_suite_is_fixed_and_named_once():
    names = [r.name for r in bs.SUITE]
    assert len(names) == len(set(names)) and 12 <= len(names) <= 16
    assert sum(r.artifacts == {"root_drift_m_s": bs.DRIFT} for r in bs.SUITE) == 3
    assert len({r.seed for r in bs.SUITE}) == len(names)  # every input its own fixed seed
    screen = [r.name for r in bs.suite_runs("screen")]
    assert 0 < len(screen) < len(names) and set(screen) <= set(names)
    assert [r.name for r in bs.suite_runs("full", "walk_drift,walk_all")] == ["walk_all", "walk_drift"]
    with pytest.raises(SystemExit):
        bs.suite_runs("full", "walk_al")


def test_relative_figures_and_checks_by_hand():
    clean = summary(skate=0.10, chatter=2, jitter=2.0)
    given = summary(pen=0.05, ground=3.0, held=30.0, skate=0.40, chatter=9, jitter=4.0)
    refined = summary(pen=0.004, ground=1.0, held=0.5, skate=0.16, chatter=2, jitter=2.4)
    f = bs.relative_figures(clean, given, refined, {"root_relative_m": 0.03, "global_m": 0.5},
                            {"root_relative_m": 0.045, "global_m": 0.1})
    assert f["skate_excess_removed"] == pytest.approx((0.40 - 0.16) / (0.40 - 0.10))  # 80 %
    assert f["jitter_ratio_refined"] == pytest.approx(1.2) and f["jitter_ratio_input"] == pytest.approx(2.0)
    assert f["self_penetration_max_cm"] == [0.0, 5.0, 0.4] and f["mpjpe_rr_cm"] == [3.0, 4.5]
    assert f["foot_chatter_frames"] == [2, 9, 2]
    row = {"run": "x", "held_whole": True, "figures": f, "artifacts": {"arm_penetration_m": 0.05, "jitter_rad": 0.03}}
    checks = bs.row_checks(row)
    assert all(checks.values()), checks
    # without a pose artifact the refined pose may not be further from the clean one than the input's
    row["artifacts"] = {"root_drift_m_s": 0.3}
    checks = bs.row_checks(row)
    assert checks["mpjpe_rr"] is False
    assert checks["jitter_ratio"] is True  # no jitter added: 1.2x is above 1.1 but under the input's 2.0x
    # the input skates no more than the clean clip: nothing to remove, the figure does not apply
    same = bs.relative_figures(clean, summary(skate=0.105), refined, {"root_relative_m": 0, "global_m": 0},
                               {"root_relative_m": 0, "global_m": 0})
    assert same["skate_excess_removed"] is None
    refined["foot_chatter_frames"] = 3
    f2 = bs.relative_figures(clean, given, refined, {"root_relative_m": 0.03, "global_m": 0.5},
                             {"root_relative_m": 0.07, "global_m": 0.1})
    c2 = bs.row_checks({"held_whole": False, "figures": f2, "artifacts": {"arm_penetration_m": 0.05}})
    assert not c2["foot_chatter"] and not c2["mpjpe_rr"] and not c2["held_whole"]


def test_a_config_gets_a_table_of_its_own():
    assert bs.table_name("full", None) == "suite_full"
    assert bs.table_name("screen", Path("benchmarks/configs/ppo_stance_hold.toml")) == "suite_screen_ppo_stance_hold"
    assert bs.table_name("screen", None, seed=1) == "suite_screen_seed1"


def test_summary_takes_medians_and_worsts():
    def row(name, skate, jitter, rr):
        f = {"skate_excess_removed": skate, "jitter_ratio_refined": jitter, "mpjpe_rr_cm": [1.0, rr]}
        return {"run": name, "held_whole": True, "figures": f,
                "checks": {k: (name != "b" if k == "skate_excess_removed" else True) for k in bs.TARGETS}}

    s = bs.suite_summary([row("a", 0.9, 1.0, 2.0), row("b", 0.5, 1.2, 5.0), row("c", None, 1.05, 3.0)])
    assert s["skate_excess_removed"] == {"median": 0.7, "worst": 0.5}
    assert s["jitter_ratio"] == {"median": 1.05, "worst": 1.2} and s["mpjpe_rr_cm"] == {"median": 3.0, "worst": 5.0}
    assert s["median_met"] == {"skate_excess_removed": False, "jitter_ratio": True, "mpjpe_rr": True}
    assert s["misses"]["skate_excess_removed"] == ["b"] and s["held_whole"] == "3 of 3"


@pytest.mark.slow
@needs_shared(DEEPMIMIC / "humanoid3d_walk.txt")
def test_one_run_end_to_end_on_the_cpu_and_stale_rows(tmp_path, monkeypatch):
    monkeypatch.setenv("WARPCLEAN_COMMIT", "abc1234")
    out = tmp_path / "suite"
    assert bs.main(["--runs", "walk_drift", "--max-iterations", "2", "--num-envs", "2", "--device", "cpu",
                    "--out", str(out)]) == 0
    table = json.loads((out / "suite_full.json").read_text())
    row = table["rows"]["walk_drift"]
    assert row["commit"] == "abc1234" and row["iterations"] == 2 and row["card"] and row["date"]
    f = row["figures"]
    skate_clean, skate_input, _ = f["foot_skate_m_s"]
    assert skate_input > skate_clean + 0.2  # the 0.3-m/s drift shows in the input's feet
    assert f["mpjpe_rr_cm"][0] == pytest.approx(0.0, abs=1e-3)  # a drift moves the whole body: the pose is clean
    assert f["mpjpe_global_cm"][0] > 10.0
    bodies = row["mpjpe_rr_per_body_cm"]
    assert max(bodies["input"].values()) < 1e-3 and "pelvis" not in bodies["refined"]  # the root is left out
    assert np.mean(list(bodies["refined"].values())) == pytest.approx(f["mpjpe_rr_cm"][1], abs=0.01)
    assert set(row["checks"]) == set(bs.TARGETS)
    md = (out / "suite_full.md").read_text()
    assert "| walk_drift |" in md and "1 current rows" in md
    # a later code commit makes the row stale: marked, and out of the summary
    monkeypatch.setenv("WARPCLEAN_COMMIT", "def5678")
    assert bs.main(["--render", "--out", str(out)]) == 0
    md = (out / "suite_full.md").read_text()
    assert "| walk_drift (stale) |" in md and "0 current rows" in md
    # so does another definition of its input (a row made before the suite's artifacts changed)
    monkeypatch.setenv("WARPCLEAN_COMMIT", "abc1234")
    assert bs.is_current(row, "abc1234") and not bs.is_current(row, "abc1234-dirty")
    assert not bs.is_current(dict(row, definition=dict(row["definition"], seed=0)), "abc1234")
    assert not bs.is_current(dict(row, error="x"), "abc1234")
    # --skip-done leaves out a run with a current row only
    assert bs.main(["--runs", "walk_drift", "--skip-done", "--out", str(out), "--device", "cpu"]) == 0
    assert json.loads((out / "suite_full.json").read_text())["rows"]["walk_drift"]["date"] == row["date"]
