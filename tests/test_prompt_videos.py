"""Prompt videos from saved experts."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3 import SAC

from founder_gym.cli.main import main
from founder_gym.envs.wrappers import SB3ObservationWrapper
from founder_gym.eval.prompt_videos import expert_path, render_prompt_video


def _save_expert(root, task="reach-top-left"):
    env = SB3ObservationWrapper(gym.make(f"founder/{task}-v0"), ("state",))
    model = SAC("MlpPolicy", env, seed=0, learning_starts=10, verbose=0)
    model.learn(20)
    path = expert_path(root, task)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    return model


def test_prompt_video_of_a_saved_expert(tmp_path, capsys):
    _save_expert(tmp_path)
    video = render_prompt_video(tmp_path, "reach-top-left", warmup=5)
    assert video.shape == (8, 64, 64, 3) and video.dtype == np.uint8
    assert np.array_equal(video, render_prompt_video(tmp_path, "reach-top-left", warmup=5))
    out = tmp_path / "prompt.npy"
    assert (
        main(
            ["prompt-video", "--from", str(tmp_path), "--task", "reach-top-left", "--out", str(out)]
        )
        == 0
    )
    assert np.load(out).shape == (8, 64, 64, 3) and out.with_suffix(".gif").exists()
    assert (
        main(["prompt-video", "--from", str(tmp_path), "--task", "reach-center", "--out", str(out)])
        == 2
    )
    assert "no saved expert" in capsys.readouterr().out
