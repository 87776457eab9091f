"""The world model: shapes, resets, learning on a toy dataset, exact resume, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from founder_gym.common.errors import NonFiniteLossError
from founder_gym.common.training_state import CHECKPOINT_DIR, WEIGHTS_FILE
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.sampler import SequenceSampler
from founder_gym.data.storage import DatasetError
from founder_gym.worldmodel import CheckpointError, WorldModel, WorldModelConfig, preset
from founder_gym.worldmodel.checkpoint import load_world_model
from founder_gym.worldmodel.config import TrainConfig
from founder_gym.worldmodel.trainer import train_world_model
from tests.toy_data import write_square_dataset

SIZE = 32


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return write_square_dataset(tmp_path_factory.mktemp("wm") / "square-v0", size=SIZE)


def tiny(**train):
    p = preset("tiny", image_size=SIZE, **train)
    return p.model, p.train


def test_config_errors_name_the_value():
    with pytest.raises(ValueError, match="image_size 60"):
        WorldModelConfig(image_size=60)
    with pytest.raises(ValueError, match="unimix"):
        WorldModelConfig(unimix=1.5)
    with pytest.raises(ValueError, match="'fp16'"):
        TrainConfig(precision="fp16")
    with pytest.raises(ValueError, match="unknown world-model preset 'huge'"):
        preset("huge")
    with pytest.raises(ValueError, match="unknown training options"):
        preset("tiny", learning_rate=1.0)
    assert preset("paper").model.deter == 1024 and preset("paper").train.batch_size == 48


def test_shapes_of_observe_imagine_decode(toy):
    model_config, _ = tiny()
    torch.manual_seed(0)
    model = WorldModel(model_config, action_dim=2)
    batch = SequenceSampler(OfflineDataset(toy), 3, 6, seed=0).sample()
    post, prior = model.observe(batch["image"], batch["action"], batch["is_first"])
    c = model_config
    assert post.deter.shape == (3, 6, c.deter) and post.stoch.shape == (3, 6, c.stoch_size)
    assert post.logits.shape == (3, 6, c.stoch, c.classes)
    assert torch.allclose(post.probs.sum(-1), torch.ones(3, 6, c.stoch))
    assert prior.deter.shape == post.deter.shape
    onehot = post.stoch.reshape(3, 6, c.stoch, c.classes)
    assert torch.allclose(onehot.detach().sum(-1), torch.ones(3, 6, c.stoch))
    assert model.decode(post).shape == (3, 6, SIZE, SIZE, 3)
    start = post.index(slice(None), -1)
    states, actions = model.imagine(lambda s: torch.tanh(s.deter[:, :2]), start, horizon=5)
    assert states.deter.shape == (3, 6, c.deter) and actions.shape == (3, 5, 2)
    total, metrics, _ = model.loss(batch)
    assert total.ndim == 0 and {"image", "kl", "cont", "image_mse"} <= set(metrics)


@pytest.mark.parametrize("posterior", ["history", "observation"])
def test_only_genrls_posterior_ignores_h(posterior):
    """GenRL's world model: its posterior q(s_t | embed(o_t)) does not change when h does
    (FOUNDER's, q(s_t | h_t, embed(o_t)), does); the prior still follows h either way."""
    from dataclasses import replace

    from founder_gym.worldmodel.rssm import State

    torch.manual_seed(0)
    config = replace(tiny()[0], posterior=posterior)
    rssm = WorldModel(config, action_dim=2).rssm
    embed, action = torch.randn(4, rssm.post_out[0].in_features), torch.randn(4, 2)
    if posterior == "history":
        embed = embed[:, config.deter :]
    first = torch.zeros(4, dtype=torch.bool)
    base = rssm.initial(4)
    prev = State(torch.randn(4, config.deter), base.stoch, base.logits)
    moved = State(prev.deter + 3 * torch.randn_like(prev.deter), prev.stoch, prev.logits)
    post_a, prior_a = rssm.obs_step(prev, action, embed, first, sample=False)
    post_b, prior_b = rssm.obs_step(moved, action, embed, first, sample=False)
    assert not torch.allclose(post_a.deter, post_b.deter)
    assert not torch.allclose(prior_a.logits, prior_b.logits)
    same = torch.allclose(post_a.logits, post_b.logits)
    assert same == (posterior == "observation")
    with pytest.raises(ValueError, match="posterior must be one of"):
        replace(config, posterior="frame")


def test_is_first_resets_the_state(toy):
    model_config, _ = tiny()
    model = WorldModel(model_config, action_dim=2)
    batch = SequenceSampler(OfflineDataset(toy), 2, 5, seed=0).sample()
    images, actions = batch["image"].clone(), batch["action"].clone()
    is_first = torch.zeros(2, 5, dtype=torch.bool)
    is_first[:, 3] = True
    images[1, :3] = images[0, :3].flip(1)  # sequence 1 differs before the reset only
    actions[1, :3] = -actions[0, :3]
    images[1, 3:], actions[1, 3:] = images[0, 3:], actions[0, 3:]
    post, _ = model.observe(images, actions, is_first, sample=False)
    assert not torch.allclose(post.deter[0, 2], post.deter[1, 2])
    torch.testing.assert_close(post.deter[0, 3:], post.deter[1, 3:])


def test_bad_inputs_raise():
    model = WorldModel(preset("tiny", image_size=SIZE).model, action_dim=2)
    with pytest.raises(ValueError, match="uint8"):
        model.observe(torch.zeros(1, 2, SIZE, SIZE, 3), torch.zeros(1, 2, 2), torch.ones(1, 2))
    images = torch.zeros(1, 2, SIZE, SIZE, 3, dtype=torch.uint8)
    with pytest.raises(ValueError, match="action_dim 2"):
        model.observe(images, torch.zeros(1, 2, 3), torch.ones(1, 2))
    with pytest.raises(ValueError, match="action_dim"):
        WorldModel(preset("tiny").model, action_dim=0)


def test_bf16_matches_fp32_on_a_fixed_batch(toy):
    model_config, _ = tiny()
    torch.manual_seed(0)
    fp32 = WorldModel(model_config, 2)
    bf16 = WorldModel(model_config, 2, precision="bf16")
    bf16.load_state_dict(fp32.state_dict())
    batch = SequenceSampler(OfflineDataset(toy), 4, 8, seed=3).sample()
    torch.manual_seed(1)
    a, ma, _ = fp32.loss(batch)
    torch.manual_seed(1)
    b, mb, _ = bf16.loss(batch)
    assert abs(float(a.detach()) - float(b.detach())) / float(a.detach()) < 2e-2
    assert abs(float(ma["image_mse"]) - float(mb["image_mse"])) / float(ma["image_mse"]) < 2e-2


def test_learns_the_toy_dynamics(toy, tmp_path):
    model_config, train_config = tiny()
    data = OfflineDataset(toy)
    torch.manual_seed(0)
    untrained = WorldModel(model_config, 2)
    batch = SequenceSampler(data, 16, 8, seed=5).sample()
    first = float(untrained.loss(batch)[0].detach())
    result = train_world_model(data, tmp_path / "run", model_config, train_config, progress=False)
    trained = load_world_model(tmp_path / "run")
    last = float(trained.loss(batch)[0].detach())
    assert result.step == train_config.steps
    assert last < 0.5 * first, (first, last)
    q = result.quality
    assert q.openloop_mse < 0.75 * q.copy_mse, q
    assert q.recon_mse < q.mean_image_mse, q
    assert (tmp_path / "run" / "eval.json").exists()
    assert list((tmp_path / "run" / "videos").glob("openloop_*.gif"))
    assert list((tmp_path / "run" / "tb").iterdir())


def test_resume_is_bit_identical(toy, tmp_path):
    model_config, train_config = tiny(checkpoint_every=3, steps=6)
    train_world_model(
        toy, tmp_path / "a", model_config, train_config, progress=False, evaluate_at_end=False
    )
    train_world_model(toy, tmp_path / "b", model_config, train_config, steps=3, progress=False)
    result = train_world_model(
        toy, tmp_path / "b", resume=True, progress=False, evaluate_at_end=False
    )
    assert result.step == 6 and result.steps_run == 3
    a = load_file(str(tmp_path / "a" / CHECKPOINT_DIR / WEIGHTS_FILE))
    b = load_file(str(tmp_path / "b" / CHECKPOINT_DIR / WEIGHTS_FILE))
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key


def test_existing_run_and_missing_checkpoint(toy, tmp_path):
    model_config, train_config = tiny(steps=2, checkpoint_every=1)
    with pytest.raises(CheckpointError, match="not a world-model run"):
        train_world_model(toy, tmp_path / "none", resume=True, progress=False)
    with pytest.raises(CheckpointError, match="missing"):
        load_world_model(tmp_path / "none")
    train_world_model(
        toy, tmp_path / "r", model_config, train_config, progress=False, evaluate_at_end=False
    )
    with pytest.raises(FileExistsError, match="--resume"):
        train_world_model(toy, tmp_path / "r", model_config, train_config, progress=False)


def test_resume_on_another_dataset_is_refused(toy, tmp_path):
    model_config, train_config = tiny(steps=1)
    train_world_model(
        toy, tmp_path / "r", model_config, train_config, progress=False, evaluate_at_end=False
    )
    other = write_square_dataset(tmp_path / "other-v0", episodes=3, size=SIZE)
    with pytest.raises(DatasetError, match="episodes"):
        train_world_model(other, tmp_path / "r", resume=True, steps=2, progress=False)
    with pytest.raises(DatasetError, match="image_size"):
        train_world_model(toy, tmp_path / "s", preset("tiny").model, train_config, progress=False)


def test_non_finite_loss_stops_and_keeps_the_checkpoint(toy, tmp_path, monkeypatch):
    model_config, train_config = tiny(steps=4, checkpoint_every=2)
    original = WorldModel.loss
    calls = {"n": 0}

    def poisoned(self, batch):
        total, metrics, post = original(self, batch)
        calls["n"] += 1
        if calls["n"] == 3:
            metrics["kl_loss"] = torch.tensor(float("nan"))
        return total, metrics, post

    monkeypatch.setattr(WorldModel, "loss", poisoned)
    with pytest.raises(NonFiniteLossError, match="'kl_loss' is nan at step 2"):
        train_world_model(toy, tmp_path / "r", model_config, train_config, progress=False)
    state = json.loads((tmp_path / "r" / CHECKPOINT_DIR / "state.json").read_text())
    assert state["step"] == 2
    load_world_model(tmp_path / "r")


def test_sampler_batches_depend_on_the_batch_index_only(toy):
    data = OfflineDataset(toy)
    stream = SequenceSampler(data, 4, 8, seed=2)
    batches = [stream.sample()["start"] for _ in range(3)]
    resumed = SequenceSampler(data, 4, 8, seed=2, start_batch=2)
    assert torch.equal(resumed.sample()["start"], batches[2])
    held = SequenceSampler(data, 64, 8, seed=0, episodes=[1, 3])
    assert set(held.sample()["episode"].tolist()) <= {1, 3}
    assert np.all(held.sample()["episode"].numpy() % 2 == 1)
