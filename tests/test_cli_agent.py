"""The agent CLI's input checks, and which errors the CLI prints as one line."""

from __future__ import annotations

import numpy as np
import pytest

from founder_gym.cli import main as cli_main
from founder_gym.cli.main import main
from founder_gym.common.errors import CheckpointError, NonFiniteLossError


def test_learn_refuses_bad_prompt_videos(tmp_path, capsys):
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((8, 16, 16), np.float32))
    base = ["learn", "reach", "--dataset", str(tmp_path), "--out", str(tmp_path / "a")]
    assert main([*base, "--prompt-video", str(bad)]) == 2
    assert "must be uint8 (F, H, W, 3)" in capsys.readouterr().out
    assert main([*base, "--prompt-video", str(tmp_path / "missing.npy")]) == 2
    assert "no prompt video" in capsys.readouterr().out


def test_learn_takes_a_prompt_or_universal(tmp_path, capsys):
    base = ["learn", "reach", "--dataset", str(tmp_path), "--out", str(tmp_path / "a")]
    assert main(base) == 2
    assert "give a prompt (--prompt, --prompt-video or --task) or --universal" in (
        capsys.readouterr().out
    )
    assert main([*base, "--prompt", "go left", "--universal"]) == 2
    assert "not both" in capsys.readouterr().out
    assert main([*base, "--universal", "--from-universal"]) == 2
    assert "fine-tunes a prompt's policy" in capsys.readouterr().out
    assert main([*base, "--universal", "--reground"]) == 2
    assert "--reground applies to a bundle" in capsys.readouterr().out


def test_ground_refuses_a_folder_that_is_no_run(tmp_path, capsys):
    args = ["ground", str(tmp_path), "--prompt", "go left", "--out", str(tmp_path / "g.png")]
    assert main(args) == 2
    assert "not a FOUNDER run directory" in capsys.readouterr().out


def test_evaluate_refuses_a_missing_agent(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "none"), "--task", "reach-top-left"]) == 2
    assert "not a saved FOUNDER agent" in capsys.readouterr().out


def test_learn_refuses_bad_stage_steps(tmp_path, capsys):
    base = ["learn", "reach", "--dataset", str(tmp_path), "--out", str(tmp_path / "a")]
    assert main([*base, "--prompt", "go left", "--stage-steps", "wm:100"]) == 2
    assert "STAGE=STEPS, got 'wm:100'" in capsys.readouterr().out
    assert main([*base, "--prompt", "go left", "--stage-steps", "critic=100"]) == 2
    assert "unknown stage 'critic'" in capsys.readouterr().out


def test_stage_steps_replace_the_preset_budgets():
    from founder_gym.agents import Founder

    agent = Founder("reach", preset="tiny", stage_steps={"wm": 7, "behavior": 9, "aligner": 5})
    config = agent.config(64)
    assert (config.wm_train.steps, config.behavior.steps, config.aligner.steps) == (7, 9, 5)
    assert config.mapping.steps == Founder("reach", preset="tiny").config(64).mapping.steps


def test_random_baseline_folder_is_evaluated_and_compared(tmp_path, capsys):
    agent = tmp_path / "random"
    assert main(["baseline", "random", "--seed", "3", "--out", str(agent)]) == 0
    args = ["evaluate", str(agent), "--task", "reach-top-left", "--episodes", "2"]
    assert main(args) == 0
    first = (agent / "eval" / "reach-top-left-v0-seed0.json").read_text()
    assert main(args) == 0  # seeded: the same episodes again
    assert (agent / "eval" / "reach-top-left-v0-seed0.json").read_text() == first
    assert main(["compare", str(agent), "--out", str(tmp_path / "results")]) == 0
    assert "random" in (tmp_path / "results" / "comparison.md").read_text()
    assert main([*args, "--pseudo"]) == 2
    assert "needs a FOUNDER agent" in capsys.readouterr().out


@pytest.mark.parametrize(
    "error",
    [
        CheckpointError("runs/x/wm: no checkpoint"),
        NonFiniteLossError("the loss term kl is nan"),
        ValueError("bad value"),
        KeyError("unknown task"),
        FileExistsError("already there"),
        ImportError("pip install founder-gym[clip]"),
    ],
)
def test_user_errors_print_one_line_and_exit_2(monkeypatch, capsys, error):
    def fail(args, console):
        raise error

    monkeypatch.setattr(cli_main, "_cmd_tasks", fail)
    assert main(["tasks"]) == 2
    out = capsys.readouterr().out
    assert out.startswith("error: ") and out.count("\n") == 1


@pytest.mark.parametrize("error", [RuntimeError("a bug"), TypeError("a bug")])
def test_bugs_keep_their_traceback(monkeypatch, error):
    def fail(args, console):
        raise error

    monkeypatch.setattr(cli_main, "_cmd_tasks", fail)
    with pytest.raises(type(error), match="a bug"):
        main(["tasks"])


def test_every_command_module_keeps_its_heavy_imports_lazy():
    import subprocess
    import sys

    code = (
        "import sys, founder_gym.cli.main; print(sorted(m for m in ('torch', 'mujoco', "
        "'dm_control', 'stable_baselines3', 'transformers') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"
