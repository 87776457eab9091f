"""The comparison table from evaluation files."""

from __future__ import annotations

import json

import pytest

from founder_gym.cli.main import main
from founder_gym.eval.compare import comparison, to_markdown


def _agent(root, name, reward, scores):
    agent = root / name
    (agent / "eval").mkdir(parents=True)
    (agent / "agent.json").write_text(json.dumps({"reward": reward}))
    for task, values in scores.items():
        result = {"env_id": f"founder/{task}-v0", "normalized": values}
        (agent / "eval" / f"{task}-seed0.json").write_text(json.dumps(result))
    return agent


def test_comparison_means_over_seeds(tmp_path, capsys):
    a = _agent(
        tmp_path, "f0", "temporal_distance", {"cheetah-run": [0.8, 0.6], "cheetah-stand": [1.0]}
    )
    b = _agent(tmp_path, "f1", "temporal_distance", {"cheetah-run": [0.4, 0.6]})
    c = _agent(tmp_path, "c0", "cosine", {"cheetah-run": [0.2]})
    result = comparison([c, a, b])
    assert result["methods"] == ["FOUNDER", "FOUNDER w/o TempD"]  # the paper's order
    run = result["cells"]["cheetah-run"]
    assert run["FOUNDER"] == {"mean": pytest.approx(0.6), "std": pytest.approx(0.1), "seeds": 2}
    assert run["FOUNDER w/o TempD"]["mean"] == pytest.approx(0.2)
    assert result["cells"]["cheetah-stand"]["FOUNDER w/o TempD"] is None
    assert result["cells"]["overall"]["FOUNDER"]["mean"] == pytest.approx(0.8)
    assert "0.60 +- 0.10 (2)" in to_markdown(result)
    assert main(["compare", str(a), str(b), str(c), "--out", str(tmp_path / "res")]) == 0
    assert (tmp_path / "res" / "comparison.md").exists()
    assert (tmp_path / "res" / "comparison.png").stat().st_size > 1000
    assert main(["compare", str(tmp_path)]) == 2
    assert "not a saved agent" in capsys.readouterr().out


def test_learning_curves_plot(tmp_path):
    from founder_gym.eval.plots import plot_curves

    lines = [json.dumps({"step": s, "reward": -1 + s / 100, "return": s}) for s in (10, 20, 30)]
    (tmp_path / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    out = plot_curves(
        {"founder": tmp_path / "metrics.jsonl"}, ("reward", "return"), tmp_path / "c.png"
    )
    assert out.stat().st_size > 1000
    with pytest.raises(FileNotFoundError, match="no metrics"):
        plot_curves({"x": tmp_path / "none.jsonl"}, ("reward",), tmp_path / "d.png")
