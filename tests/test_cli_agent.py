"""The agent CLI's input checks."""

from __future__ import annotations

import numpy as np

from founder_gym.cli.main import main


def test_learn_refuses_bad_prompt_videos(tmp_path, capsys):
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((8, 16, 16), np.float32))
    base = ["learn", "reach", "--dataset", str(tmp_path), "--out", str(tmp_path / "a")]
    assert main([*base, "--prompt-video", str(bad)]) == 2
    assert "must be uint8 (F, H, W, 3)" in capsys.readouterr().out
    assert main([*base, "--prompt-video", str(tmp_path / "missing.npy")]) == 2
    assert "no prompt video" in capsys.readouterr().out


def test_evaluate_refuses_a_missing_agent(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "none"), "--task", "reach-top-left"]) == 2
    assert "not a saved FOUNDER agent" in capsys.readouterr().out
