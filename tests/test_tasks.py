"""The task table matches the paper's prompt table, and normalisation is (R - rnd)/(exp - rnd)."""

import csv
from pathlib import Path

import pytest

from founder_gym import TASKS, get_task, normalized_score, tasks_of_domain
from founder_gym.tasks import DMC_DOMAINS

PAPER_TABLE = Path(__file__).resolve().parents[2] / "shared" / "paper" / "tasks.csv"


@pytest.mark.skipif(
    not PAPER_TABLE.exists(), reason="the paper's task table is not beside the repo"
)
def test_dmc_rows_match_the_paper_table():
    with PAPER_TABLE.open() as f:
        rows = {r["task"]: r for r in csv.DictReader(f) if r["domain"] in DMC_DOMAINS}
    assert len(rows) == 14
    for name, row in rows.items():
        spec = TASKS[name]
        assert spec.prompt == row["prompt"]
        assert spec.expert_score == float(row["expert_score"])
        assert spec.random_score == float(row["random_score"])


def test_normalized_score_formula():
    spec = get_task("cheetah-run")
    assert normalized_score("cheetah-run", spec.random_score) == 0.0
    assert normalized_score("founder/cheetah-run-v0", spec.expert_score) == 1.0
    assert normalized_score("cheetah-run", 449.5) == pytest.approx((449.5 - 9) / (890 - 9))


def test_spec_fields():
    spec = get_task("founder/quadruped-walk-v0")
    assert (spec.domain, spec.task, spec.episode_steps) == ("quadruped", "walk", 500)
    assert spec.env_id == "founder/quadruped-walk-v0"
    assert [s.task for s in tasks_of_domain("stickman")] == ["stand", "walk", "run", "flip"]


def test_get_task_rejects_non_strings():
    with pytest.raises(TypeError, match="int"):
        get_task(3)
