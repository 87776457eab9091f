"""Stage health: the judges on hand-made diagnostics, a world model that learned nothing
reported unhealthy (at the end of training, by ``run_health``, by ``founder-gym doctor``
and at the top of the report), and the doctor's errors."""

from __future__ import annotations

import json
import logging
import math
from types import SimpleNamespace

import pytest
import torch

from founder_gym.common.health import (
    THRESHOLDS,
    StageHealth,
    aligner_health,
    behaviour_health,
    distance_health,
    format_health,
    mapping_health,
    read_metric,
    warn_if_unhealthy,
    world_model_health,
)
from founder_gym.common.run_layout import RunLayout
from founder_gym.eval.doctor import run_health
from tests.toy_data import write_square_dataset

SIZE = 32


def test_world_model_must_beat_both_references():
    good = {"recon_mse": 0.001, "copy_mse": 0.004, "mean_image_mse": 0.01, "step": 400}
    assert world_model_health(good).healthy is True
    beaten_by_copy = {**good, "recon_mse": 0.005}
    beaten_by_mean = {**good, "mean_image_mse": 0.0008}
    for quality in (beaten_by_copy, beaten_by_mean):
        verdict = world_model_health(quality)
        assert verdict.healthy is False and verdict.remedy
        assert "copy" in verdict.reference and "mean" in verdict.reference
    assert world_model_health({**good, "recon_mse": math.nan}).healthy is False
    missing = world_model_health({"recon_mse": 0.001})
    assert missing.healthy is None and "copy_mse" in missing.detail


def test_distance_and_mapping_need_a_margin_over_chance():
    assert distance_health({"spearman_positive_gap": 0.5}).healthy is True
    margin = THRESHOLDS.distance_min_spearman
    assert distance_health({"spearman_positive_gap": margin / 2}).healthy is False
    assert distance_health({"spearman_positive_gap": -0.3}).healthy is False
    constant = distance_health({"spearman_positive_gap": math.nan})
    assert constant.healthy is False and "constant" in constant.detail
    assert distance_health({}).healthy is None

    assert mapping_health({"closer_to_true_than_random": 0.97, "ratio": 0.3}).healthy is True
    assert mapping_health({"closer_to_true_than_random": 0.52}).healthy is False  # ~chance
    assert mapping_health({"closer_to_true_than_random": 0.2}).healthy is False
    assert mapping_health({"held_out_kl": 0.5}).healthy is None


def test_behaviour_needs_a_rising_reward():
    rising = [-0.9 + 0.01 * k for k in range(15)]
    verdict = behaviour_health(rising)
    assert verdict.healthy is True and verdict.value == pytest.approx(0.12)
    flat = [-0.5 + 0.001 * (-1) ** k for k in range(15)]
    assert behaviour_health(flat).healthy is False
    assert behaviour_health(rising[::-1]).healthy is False
    few = behaviour_health([-0.6])
    assert few.healthy is None and "1 logged" in few.detail


def test_aligner_must_raise_the_cosine_or_say_why_not():
    diag = {"checked": True, "gain": 0.2, "cosine_text_clip": 0.1, "cosine_aligned_clip": 0.3}
    assert aligner_health(diag).healthy is True
    assert aligner_health({**diag, "gain": -0.01}).healthy is False
    skipped = aligner_health({"checked": False, "reason": "no captioner for domain 'x'"})
    assert skipped.healthy is None and "captioner" in skipped.detail


def test_warning_and_table_name_stage_number_reference_remedy(caplog):
    bad = world_model_health({"recon_mse": 0.17, "copy_mse": 0.004, "mean_image_mse": 0.01})
    ok = mapping_health({"closer_to_true_than_random": 0.9})
    skipped = StageHealth("behaviour", "reward rise", None, "-", None, "", "not trained")
    with caplog.at_level(logging.WARNING, logger="founder_gym"):
        warn_if_unhealthy(ok)
        warn_if_unhealthy(bad)
    (record,) = caplog.records
    for part in ("world model", "0.17", "0.004", "0.01", "more steps"):
        assert part in record.getMessage()
    table = format_health([bad, ok, skipped])
    assert len(table.splitlines()) == 6
    assert "UNHEALTHY" in table and "OK" in table and "not checked" in table
    assert "more steps" in table and "1 OK, 1 UNHEALTHY, 1 not checked" in table
    markdown = format_health([bad, ok, skipped], markdown=True)
    assert markdown.startswith("| stage |") and markdown.count("\n|") == 4


def test_aligner_diagnostic_gain_and_unknown_domain(tmp_path):
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.vlm.aligner import Aligner, aligner_diagnostic, aligner_split

    data = OfflineDataset(write_square_dataset(tmp_path / "square-v0", 12, 12, SIZE))
    train, held = aligner_split(len(data))
    assert held == [9] and 9 not in train and aligner_split(3) == ([0, 1, 2], [0, 1, 2])
    torch.manual_seed(0)
    dim = 16

    class WordVLM:  # a text embedding from the caption's words, deterministic
        frames_per_clip, identity = 4, "words"

        def embed_text(self, texts, progress=None):
            rows = [
                torch.randn(dim, generator=torch.Generator().manual_seed(len(t))) for t in texts
            ]
            return torch.nn.functional.normalize(torch.stack(rows), dim=-1)

    embeddings = [
        torch.nn.functional.normalize(torch.randn(n + 1, dim), dim=-1) for n in data.lengths
    ]
    model = Aligner(dim).eval()
    diag = aligner_diagnostic(model, WordVLM(), data, embeddings, held, clips=6)
    assert diag["checked"] and diag["clips"] == 6
    assert diag["gain"] == pytest.approx(diag["cosine_aligned_clip"] - diag["cosine_text_clip"])
    assert aligner_health(diag).healthy is (diag["gain"] > 0)
    other = aligner_diagnostic(model, WordVLM(), SimpleNamespace(domain="nowhere"), [], [0])
    assert other == {"checked": False, "reason": "no captioner for domain 'nowhere'"}


def _untrained_run(root) -> RunLayout:
    """A FOUNDER run under ``root`` whose world model trained for 1 step."""
    from founder_gym.worldmodel.config import preset
    from founder_gym.worldmodel.trainer import train_world_model

    data = write_square_dataset(root / "square-v0", episodes=20, length=24, size=SIZE)
    run = RunLayout(root / "run")
    run.root.mkdir()
    run.meta.write_text(json.dumps({"domain": "reach", "preset": "tiny", "vlm": "none"}))
    p = preset("tiny", image_size=SIZE)
    torch.manual_seed(0)
    train_world_model(data, run.wm.root, p.model, p.train, steps=1, progress=False)
    return run


@pytest.fixture(scope="module")
def untrained_run(tmp_path_factory):
    return _untrained_run(tmp_path_factory.mktemp("health"))


def test_a_world_model_trained_for_one_step_is_unhealthy(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="founder_gym"):
        run = _untrained_run(tmp_path)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any("world model is UNHEALTHY" in w and "recon mse" in w for w in warnings), warnings
    rows = {r.stage: r for r in run_health(run.root)}
    wm = rows["world model"]
    assert wm.healthy is False and wm.value is not None and wm.remedy
    for stage in ("aligner", "mapping", "distance", "behaviour"):
        assert rows[stage].healthy is None, rows[stage]
    assert "not trained" in rows["distance"].detail
    assert "no policy learned yet" in rows["behaviour"].detail
    # a world-model run on its own is judged too
    assert run_health(run.wm.root)[0] == wm


def test_doctor_cli_prints_the_table_and_exits_0(untrained_run, capsys):
    from founder_gym.cli.main import main

    run = untrained_run
    assert main(["doctor", str(run.root)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("world model"))
    assert "UNHEALTHY" in line and "recon mse" in line and "more steps" in line
    assert "health: 0 OK, 1 UNHEALTHY, 4 not checked" in out


def test_report_opens_with_the_health_table(untrained_run, tmp_path):
    from founder_gym.eval.report import write_report

    run = untrained_run
    page = write_report(run.root, out=tmp_path / "report.md").read_text()
    sections = [line for line in page.splitlines() if line.startswith("## ")]
    assert sections[0] == "## Health"
    health = page.split("## Health")[1].split("\n## ")[0]
    assert "| world model | recon mse |" in health and "UNHEALTHY" in health


def test_doctor_reads_policies_and_refuses_what_is_not_a_run(tmp_path, capsys):
    from founder_gym.cli.main import main

    policy = tmp_path / "run" / "behavior" / "cosine-walk-1234abcd-seed0"
    policy.mkdir(parents=True)
    (tmp_path / "run" / "founder.json").write_text("{}")
    lines = [json.dumps({"step": 10 * k, "reward": 0.1 + 0.02 * k}) for k in range(10)]
    (policy / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    assert read_metric(policy / "metrics.jsonl") == pytest.approx(
        [0.1 + 0.02 * k for k in range(10)]
    )
    rows = {r.stage: r for r in run_health(tmp_path / "run")}
    assert rows["behaviour cosine-walk-1234abcd-seed0"].healthy is True
    assert rows["world model"].detail == "not trained"

    with pytest.raises(FileNotFoundError, match="no such run directory"):
        run_health(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"empty is not a run"):
        run_health(tmp_path / "empty")
    assert main(["doctor", str(tmp_path / "empty")]) == 2
    assert "is not a run" in capsys.readouterr().out
