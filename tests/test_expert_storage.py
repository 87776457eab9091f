"""Expert storage: safetensors plus a JSON record, read weights-only; a dataset folder
never runs code (hostile pickles are refused), and a resumed expert keeps its training."""

from __future__ import annotations

import base64
import io
import json
import pathlib
import pickle
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file
from stable_baselines3 import PPO, SAC

from founder_gym.common.errors import CheckpointError
from founder_gym.data import experts
from founder_gym.data.collect import collect
from founder_gym.data.experts import (
    load_sb3_expert,
    read_expert,
    save_sb3_expert,
    sb3_policy_weights,
)
from founder_gym.data.policies import PolicyConfig, sb3_expert
from founder_gym.data.recipes import Part
from founder_gym.envs.wrappers import SB3ObservationWrapper
from founder_gym.eval.prompt_videos import render_prompt_video

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")
TASK = "reach-center"
TINY = PolicyConfig(sac_learning_starts=100, ppo_steps=32, checkpoint_every=100)
FIRST_STEPS = 300
MORE_STEPS = 200


class _TouchOnUnpickle:
    """Unpickling this calls ``Path.touch(marker)``: what a hostile dataset could run."""

    def __init__(self, marker: pathlib.Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (pathlib.Path.touch, (self.marker,))


def _hostile_zip(path: pathlib.Path, marker: pathlib.Path) -> pathlib.Path:
    """An SB3-shaped zip whose every pickled part creates ``marker`` when unpickled: the
    ``data`` JSON's cloudpickled entry (what ``SAC.load`` decodes) and ``policy.pth``."""
    payload = base64.b64encode(pickle.dumps(_TouchOnUnpickle(marker))).decode()
    weights = io.BytesIO()
    torch.save(_TouchOnUnpickle(marker), weights)
    data = {"policy_class": {":type:": "<class>", ":serialized:": payload}, "num_timesteps": 7}
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps(data))
        archive.writestr("policy.pth", weights.getvalue())
        archive.writestr("pytorch_variables.pth", weights.getvalue())
        archive.writestr("_stable_baselines3_version", "2.0.0")
    return path


def _state_env(task: str = TASK) -> gym.Env:
    return SB3ObservationWrapper(gym.make(f"founder/{task}-v0"), ("state",))


def _sac(seed: int = 0, steps: int = 40) -> SAC:
    model = SAC("MlpPolicy", _state_env(), seed=seed, learning_starts=10, batch_size=16, verbose=0)
    model.learn(steps)
    return model


def _assert_same_tensors(found: dict, expected: dict) -> None:
    assert set(found) == set(expected)
    for key, value in expected.items():
        assert torch.equal(found[key].cpu(), value.cpu()), key


def test_the_hostile_payload_does_run_when_unpickled(tmp_path):
    control = tmp_path / "control"
    pickle.loads(pickle.dumps(_TouchOnUnpickle(control)))  # the tests below are not vacuous
    assert control.exists()


def test_resuming_from_a_hostile_zip_runs_nothing(tmp_path):
    out, marker = tmp_path / "ds", tmp_path / "pwned"
    legacy = _hostile_zip(out / "experts" / f"{TASK}-explore.zip", marker)
    with pytest.raises(CheckpointError, match=f"{legacy.name}.*policy.pth"):
        collect("reach", [Part("explore", TASK, 50)], out, config=TINY, progress=False)
    assert not marker.exists()


def test_prompt_video_from_a_hostile_zip_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"
    legacy = _hostile_zip(tmp_path / "experts" / "reach-top-left-expert.zip", marker)
    with pytest.raises(CheckpointError, match=legacy.name):
        render_prompt_video(tmp_path, "reach-top-left", warmup=1)
    assert not marker.exists()


def test_a_pickle_named_safetensors_is_refused(tmp_path):
    out, marker = tmp_path / "ds", tmp_path / "pwned"
    path = out / "experts" / f"{TASK}-explore.safetensors"
    path.parent.mkdir(parents=True)
    path.write_bytes(pickle.dumps(_TouchOnUnpickle(marker)))
    with pytest.raises(CheckpointError, match=f"{path.name}: not a readable expert safetensors"):
        collect("reach", [Part("explore", TASK, 50)], out, config=TINY, progress=False)
    assert not marker.exists()


def test_collected_expert_resumes_with_its_weights_and_timesteps(tmp_path):
    out = tmp_path / "ds"
    collect("reach", [Part("explore", TASK, FIRST_STEPS)], out, config=TINY, progress=False)
    path = out / "experts" / f"{TASK}-explore.safetensors"
    record = json.loads(path.with_suffix(".json").read_text())
    assert (record["format"], record["algorithm"]) == (1, "sac")
    assert record["num_timesteps"] >= FIRST_STEPS
    assert record["hyperparameters"]["learning_starts"] == TINY.sac_learning_starts
    saved = load_file(str(path))
    optimizers = {k.split("/")[1] for k in saved if k.startswith("optimizer/")}
    assert optimizers == {"actor", "critic", "ent_coef"} and "log_ent_coef" in saved
    # Resuming (another seed: a fresh model would differ) starts from the saved state.
    model = sb3_expert(path, _state_env(), seed=123, config=TINY)
    assert model.num_timesteps == record["num_timesteps"]
    policy = {k.removeprefix("policy/"): v for k, v in saved.items() if k.startswith("policy/")}
    _assert_same_tensors(model.policy.state_dict(), policy)
    fresh = SAC("MlpPolicy", _state_env(), seed=123, verbose=0)
    assert not torch.equal(fresh.policy.state_dict()["actor.mu.weight"], policy["actor.mu.weight"])
    adam = model.critic.optimizer.state_dict()["state"][0]
    assert torch.equal(adam["exp_avg"], saved["optimizer/critic/0/exp_avg"])
    assert torch.equal(model.log_ent_coef.detach(), saved["log_ent_coef"])
    # A second run of the collection continues the count rather than restarting it.
    collect("reach", [Part("explore", TASK, FIRST_STEPS + MORE_STEPS)], out, config=TINY)
    resumed = json.loads(path.with_suffix(".json").read_text())
    assert resumed["num_timesteps"] >= record["num_timesteps"] + MORE_STEPS
    assert not list(path.parent.glob(".*.tmp")) and not path.with_suffix(".zip").exists()


def test_ppo_expert_round_trip(tmp_path):
    env = gym.make("CartPole-v1")
    model = PPO("MlpPolicy", env, seed=0, n_steps=32, batch_size=16, verbose=0)
    model.learn(64)
    path = save_sb3_expert(model, tmp_path / "cartpole.safetensors")
    loaded = load_sb3_expert(path, env, seed=9)
    assert (loaded.n_steps, loaded.batch_size, loaded.num_timesteps) == (32, 16, 64)
    _assert_same_tensors(loaded.policy.state_dict(), model.policy.state_dict())
    before, after = model.policy.optimizer.state_dict(), loaded.policy.optimizer.state_dict()
    assert before["param_groups"] == after["param_groups"]
    for index, fields in before["state"].items():
        _assert_same_tensors(after["state"][index], fields)
    loaded.learn(32, reset_num_timesteps=False)  # training continues
    with pytest.raises(CheckpointError, match="a ppo expert; action space"):
        load_sb3_expert(path, _state_env())


def test_legacy_zip_resumes_from_its_policy_weights_only(tmp_path):
    legacy = tmp_path / "ds" / "experts" / f"{TASK}-explore.zip"
    legacy.parent.mkdir(parents=True)
    old = _sac()
    old.save(legacy)
    with pytest.warns(UserWarning, match=f"legacy SB3 zip .*{legacy.name} with fresh optimisers"):
        model = sb3_expert(legacy.with_suffix(".safetensors"), _state_env(), 5, TINY)
    _assert_same_tensors(model.policy.state_dict(), sb3_policy_weights(legacy))
    assert model.num_timesteps == old.num_timesteps
    with pytest.warns(UserWarning, match="legacy SB3 zip"):
        collect("reach", [Part("explore", TASK, 50)], tmp_path / "ds", config=TINY, progress=False)
    record, _ = read_expert(legacy.with_suffix(".safetensors"))
    assert record["num_timesteps"] >= old.num_timesteps + 50


def _rewrite(path: pathlib.Path, change) -> None:
    tensors = load_file(str(path))
    record = json.loads(path.with_suffix(".json").read_text())
    change(tensors, record)
    text = json.dumps(record)
    save_file(tensors, str(path), metadata={experts.RECORD_KEY: text})
    path.with_suffix(".json").write_text(text)


def _wrong_shape(tensors, record):
    tensors["policy/actor.mu.weight"] = torch.zeros(3, 3)


def _wrong_optimizer_shape(tensors, record):
    tensors["optimizer/actor/0/exp_avg"] = torch.zeros(1)


def _missing(tensors, record):
    del tensors["policy/critic_target.qf0.0.bias"]


def _new_format(tensors, record):
    record["format"] = 99


def _foreign_hyperparameter(tensors, record):
    record["hyperparameters"]["policy_class"] = "os.system"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_wrong_shape, r"key 'actor.mu.weight' has shape \(3, 3\).*expects \(2, 256\)"),
        (_wrong_optimizer_shape, r"key 'optimizer/actor/0/exp_avg' has shape \(1,\)"),
        (_missing, r"key 'critic_target.qf0.0.bias' of the SACPolicy is missing"),
        (_new_format, "format 99 .* this version reads format 1"),
        (_foreign_hyperparameter, "hyperparameters must be"),
    ],
)
def test_a_corrupt_expert_names_the_file_and_the_key(tmp_path, change, message):
    path = save_sb3_expert(_sac(), tmp_path / "experts" / "x.safetensors")
    _rewrite(path, change)
    with pytest.raises(CheckpointError, match=f"{path.name}.*{message}"):
        load_sb3_expert(path, _state_env())


def test_a_failed_save_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    path = save_sb3_expert(_sac(steps=20), tmp_path / "x.safetensors")
    before = path.read_bytes(), path.with_suffix(".json").read_bytes()

    def killed(fd):
        raise KeyboardInterrupt("killed while writing")

    monkeypatch.setattr(experts.os, "fsync", killed)
    with pytest.raises(KeyboardInterrupt):
        save_sb3_expert(_sac(seed=1, steps=30), path)
    assert (path.read_bytes(), path.with_suffix(".json").read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.json", "x.safetensors"]


def test_the_record_inside_the_weights_wins_over_a_stale_sidecar(tmp_path):
    model = _sac()
    path = save_sb3_expert(model, tmp_path / "x.safetensors")
    stale = json.loads(path.with_suffix(".json").read_text())
    stale["num_timesteps"] = 1
    path.with_suffix(".json").write_text(json.dumps(stale))  # a kill between the renames
    with pytest.warns(UserWarning, match="disagrees with the record inside"):
        loaded = load_sb3_expert(path, _state_env())
    assert loaded.num_timesteps == model.num_timesteps


def test_prompt_video_is_the_same_from_either_format(tmp_path):
    model = SAC("MlpPolicy", _state_env("reach-top-left"), seed=0, verbose=0)
    save_sb3_expert(model, tmp_path / "new" / "experts" / "reach-top-left-expert.safetensors")
    (tmp_path / "old" / "experts").mkdir(parents=True)
    model.save(tmp_path / "old" / "experts" / "reach-top-left-expert.zip")
    videos = [render_prompt_video(tmp_path / d, "reach-top-left", warmup=3) for d in ("new", "old")]
    assert np.array_equal(*videos)


def test_an_early_stopped_runs_stages_are_three_distinct_snapshots(tmp_path):
    from founder_gym.experts.store import stage_snapshots

    snaps = tmp_path / "snapshots"
    snaps.mkdir()
    for steps in (25_000, 50_000, 75_000):
        (snaps / f"walker-stand-step{steps:09d}.json").write_text(json.dumps({"env_steps": steps}))
    (snaps / "walker-stand-100.json").write_text(json.dumps({"env_steps": 75_000}))
    chosen = {k: v.name for k, v in stage_snapshots(tmp_path, "walker-stand").items()}
    assert chosen == {
        "early": "walker-stand-step000025000.safetensors",
        "middle": "walker-stand-step000050000.safetensors",  # the tie at 37.5k goes later
        "final": "walker-stand-100.safetensors",
    }


def test_an_unfinished_run_exports_its_latest_snapshot_only_when_asked(tmp_path):
    from founder_gym.experts.store import stage_snapshots

    snaps = tmp_path / "snapshots"
    snaps.mkdir()
    for steps in (25_000, 50_000, 75_000, 100_000):
        (snaps / f"walker-run-step{steps:09d}.json").write_text(json.dumps({"env_steps": steps}))
    assert stage_snapshots(tmp_path, "walker-run")["final"].name == "walker-run-100.safetensors"
    chosen = {k: v.name for k, v in stage_snapshots(tmp_path, "walker-run", partial=True).items()}
    assert chosen == {
        "early": "walker-run-step000025000.safetensors",
        "middle": "walker-run-step000050000.safetensors",
        "final": "walker-run-step000100000.safetensors",
    }
