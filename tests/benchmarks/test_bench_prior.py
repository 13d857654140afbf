"""bench_prior end to end on the CPU: a tiny prior, then one suite run from scratch and from the prior at two budgets
(the second resuming the first) and the prior alone, every row in one table."""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import bench_prior as bp  # noqa: E402
from conftest import DEEPMIMIC, needs_shared  # noqa: E402


def test_row_keys_and_the_order_of_the_cleanups():
    class Args:
        budgets = [1.0, 2.0]

    class Run:
        name = "walk_all"

    order = list(bp.runs_of(Run, Args, Path("p.pt")))
    assert [k for k, *_ in order] == ["walk_all|prior|alone", "walk_all|scratch|1", "walk_all|scratch|2",
                                      "walk_all|prior|1", "walk_all|prior|2"]
    assert [resume for *_, resume in order] == [False, False, True, False, True]  # each start resumed to 2


@pytest.mark.slow
@needs_shared(DEEPMIMIC / "humanoid3d_walk.txt")
def test_prior_against_scratch_on_one_run(tmp_path, monkeypatch):
    from warpclean.demos.step_reach import make_demo_clip
    from warpclean.prior.files import write_prior
    from warpclean.prior.train import train_prior
    from warpclean.prior.training_set import pieces
    from warpclean.train.config import CleanConfig

    monkeypatch.setenv("WARPCLEAN_COMMIT", "abc1234")
    cfg = CleanConfig(device="cpu", max_iterations=1, max_minutes=None)
    cfg.env.num_envs, cfg.ppo.num_steps_per_env = 2, 4
    summary = train_prior(pieces(make_demo_clip(), 2.0, 1.0), cfg, tmp_path / "prior_run", quiet=True)
    prior, _ = write_prior(tmp_path / "prior_run", summary, tmp_path / "prior.pt")
    out = tmp_path / "table"
    assert bp.main(["--prior", str(prior), "--runs", "walk_drift", "--budgets", "0.01,0.1", "--num-envs", "2",
                    "--device", "cpu", "--eval-every", "1", "--out", str(out)]) == 0
    rows = json.loads((out / "prior_vs_scratch.json").read_text())["rows"]
    assert set(rows) == {"walk_drift|prior|alone", "walk_drift|scratch|0.01", "walk_drift|scratch|0.1",
                         "walk_drift|prior|0.01", "walk_drift|prior|0.1"}
    assert all("error" not in r for r in rows.values()), [r.get("error") for r in rows.values()]
    assert rows["walk_drift|prior|alone"]["iterations"] == 0
    assert rows["walk_drift|prior|0.1"]["iterations"] > rows["walk_drift|prior|0.01"]["iterations"]  # resumed
    assert rows["walk_drift|scratch|0.01"]["commit"] == "abc1234" and rows["walk_drift|prior|0.01"]["prior"] == \
        "prior.pt"
    md = (out / "prior_vs_scratch.md").read_text()
    assert "| walk_drift | prior | alone |" in md and "The prior alone" in md
