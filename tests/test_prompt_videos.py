"""Prompt videos from saved experts."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import SAC

from founder_gym.cli.main import main
from founder_gym.data.experts import save_sb3_expert
from founder_gym.envs.wrappers import SB3ObservationWrapper
from founder_gym.eval.prompt_videos import expert_path, has_expert, render_prompt_video


def _save_expert(root, task="reach-top-left", legacy=False):
    env = SB3ObservationWrapper(gym.make(f"founder/{task}-v0"), ("state",))
    model = SAC("MlpPolicy", env, seed=0, learning_starts=10, verbose=0)
    model.learn(20)
    path = expert_path(root, task)
    assert path.suffix == ".safetensors"
    if legacy:  # what collections wrote before: an SB3 zip (read weights-only)
        path.parent.mkdir(parents=True, exist_ok=True)
        model.save(path.with_suffix(".zip"))
    else:
        save_sb3_expert(model, path)
    return model


@pytest.mark.parametrize("legacy", [False, True])
def test_prompt_video_of_a_saved_expert(tmp_path, capsys, legacy):
    _save_expert(tmp_path, legacy=legacy)
    assert expert_path(tmp_path, "reach-top-left").suffix == (".zip" if legacy else ".safetensors")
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
        main(["prompt-video", "--from", str(tmp_path), "--task", "cheetah-flip", "--out", str(out)])
        == 2
    )
    assert "no expert for 'cheetah-flip'" in capsys.readouterr().out


def test_cross_embodiment_prompt_set_names_what_it_could_not_render(tmp_path, capsys):
    import json

    from founder_gym.eval.prompt_sets import prompt_specs

    _save_expert(tmp_path / "cpu-small-cheetah-v0", "cheetah-run")
    out = tmp_path / "prompts"
    args = ["prompt-set", "cross-embodiment", "--datasets", str(tmp_path), "--out", str(out)]
    assert main(args) == 0
    manifest = json.loads((out / "cross-embodiment" / "manifest.json").read_text())
    made = {v["name"]: v for v in manifest["videos"]}
    assert made["cheetah-run"]["target_tasks"] == ["walker-run", "stickman-run"]
    # Flips have no expert anywhere; the others render from the dataset's or shipped experts.
    missing = {v["name"] for v in manifest["missing"]}
    assert {"cheetah-flip", "walker-flip", "stickman-flip"} <= missing
    names = {s.name for s in prompt_specs("cross-embodiment")}
    assert missing | set(made) == names and not missing & set(made)
    for name in missing - {"cheetah-flip", "walker-flip", "stickman-flip"}:
        assert not has_expert(tmp_path / "cpu-small-walker-v0", name)
    video = np.load(out / "cross-embodiment" / "cheetah-run.npy")
    assert video.shape == (8, 64, 64, 3) and video.dtype == np.uint8
    env = gym.make("founder/walker-run-v0")  # the cheetah's run prompts the walker
    obs, _ = env.reset(seed=0, options={"prompt_video": video})
    assert np.array_equal(obs["prompt_video"], video) and obs["prompt"] == ""
    views = prompt_specs("cross-view")
    assert {s.camera for s in views if s.source_task == "kitchen-light"} == {"right", "top"}
    assert "skipped cheetah-flip" in capsys.readouterr().out
