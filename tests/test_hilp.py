"""HILP on the toy reach task: one reward-free pretraining, then a task latent per prompt.

A random reach dataset at the env's default 64x64, the shipped mini VLM, HILP's tiny preset
(pretrained once for the module). The prompted policy must end its episodes nearer a corner
the pretraining never heard of than the uniform random policy does.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from founder_gym.agents.kinds import load_agent, method_of
from founder_gym.baselines.hilp import HILP, ridge_solution
from founder_gym.baselines.hilp_nets import PRESETS, preset
from founder_gym.baselines.hilp_pretrain import pretrain
from founder_gym.baselines.hilp_sampler import TransitionSampler
from founder_gym.common.errors import CheckpointError
from founder_gym.data.collect import collect
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.episode import Episode
from founder_gym.data.recipes import Part
from founder_gym.data.storage import DatasetError, DatasetWriter
from founder_gym.tasks import TASKS, get_task
from founder_gym.vlm import load_vlm
from tests.reach_rollouts import final_distance

# A corner and a wording of it that no task-table prompt uses: nothing in the pretraining
# or the config knows it.
HIDDEN = ("bottom-right", "I want the point down at the lower right")
EPISODES, STEPS = 6, 60


@pytest.fixture(scope="module")
def hilp_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("hilp")
    data = root / "reach-v0"
    collect("reach", [Part("random", "reach-center", 5000)], data, progress=False)
    vlm = load_vlm("mini")
    agent = HILP("reach", vlm=vlm, preset="tiny", pretrain_dir=root / "pre", progress=False)
    agent.learn(data, HIDDEN[1], log_dir=root / "tb")
    return agent, vlm, data, root


def test_the_prompt_is_hidden_from_the_task_table():
    assert HIDDEN[1].lower() not in {t.prompt.lower() for t in TASKS.values()}


def test_a_prompted_latent_reaches_a_hidden_corner(hilp_run):
    agent, _, _, _ = hilp_run
    assert agent.meta["steps"] == PRESETS["tiny"].steps
    by_prompt = final_distance(agent, HIDDEN[0], EPISODES, STEPS, seed=3)
    random = final_distance(None, HIDDEN[0], EPISODES, STEPS, seed=3)
    assert by_prompt < 0.7 * random, (by_prompt, random, agent.meta["fit_r2"])


def test_the_hilbert_distance_grows_with_the_distance_between_states(hilp_run):
    agent, _, data, _ = hilp_run
    dataset = OfflineDataset(data)
    sampler = TransitionSampler(dataset, agent.config.frames, 0.9, 0.0, seed=7)
    episodes, steps = sampler.locate(400)
    with torch.no_grad():
        phi = agent.nets.hilbert.phi(agent.nets.hilbert.encode(sampler.stacks(episodes, steps)))
    pos = np.stack(
        [dataset.privileged(int(e))["state"][int(t)] for e, t in zip(episodes, steps, strict=True)]
    )
    far = np.linalg.norm(phi[:200].numpy() - phi[200:].numpy(), axis=1)
    apart = np.linalg.norm(pos[:200] - pos[200:], axis=1)
    assert np.corrcoef(far, apart)[0, 1] > 0.3


def test_the_pretraining_is_reused_resumed_and_guarded(hilp_run, tmp_path):
    agent, vlm, data, root = hilp_run
    run = root / "pre"
    weights = run / "checkpoint" / "model.safetensors"
    stamp = weights.stat().st_mtime_ns
    other = HILP("reach", vlm=vlm, preset="tiny", pretrain_dir=run, progress=False)
    other.learn(data, get_task("reach-top-right").prompt)
    assert weights.stat().st_mtime_ns == stamp  # a second prompt trains nothing
    assert other.meta["steps"] == agent.meta["steps"]
    assert not torch.allclose(other.z, agent.z)  # another prompt, another latent
    np.testing.assert_allclose(other.z.norm().item(), np.sqrt(PRESETS["tiny"].latent_dim), 1e-5)
    # another seed reuses the pretraining too (its seed draws the latent's samples)
    seeded = HILP("reach", vlm=vlm, config=preset("tiny", seed=1), pretrain_dir=run, progress=False)
    seeded.learn(data, HIDDEN[1])
    assert weights.stat().st_mtime_ns == stamp
    assert json.loads((run / "config.json").read_text())["config"]["seed"] == 0
    assert seeded.config.seed == 1 and not torch.equal(seeded.z, agent.z)

    # a larger budget resumes from the checkpoint in a copy of the folder
    import shutil

    copy = tmp_path / "pre"
    shutil.copytree(run, copy)
    config = preset("tiny")
    _, steps = pretrain(OfflineDataset(data), config, copy, steps=config.steps + 2)
    assert steps == config.steps + 2
    assert json.loads((copy / "checkpoint" / "state.json").read_text())["step"] == steps

    with pytest.raises(CheckpointError, match="latent_dim"):
        pretrain(OfflineDataset(data), preset("tiny", latent_dim=4), copy, progress=False)
    second = tmp_path / "reach2-v0"
    collect("reach", [Part("random", "reach-center", 120)], second, progress=False)
    with pytest.raises(DatasetError, match="digests differ"):
        pretrain(OfflineDataset(second), config, copy, progress=False)


def test_saved_agents_reload_and_act_the_same(hilp_run, tmp_path):
    agent, _, _, _ = hilp_run
    path = agent.save(tmp_path / "hilp")
    assert method_of(path) == "HILP"
    loaded = load_agent(path, get_task("reach-bottom-right").env_id)
    assert isinstance(loaded, HILP) and loaded.meta["prompt"] == HIDDEN[1]
    env = gym.make(get_task("reach-bottom-right").env_id)
    obs = env.reset(seed=5)[0]
    action, state = agent.predict(obs)
    again, state2 = loaded.predict(obs)
    np.testing.assert_allclose(action, again, rtol=1e-6)
    assert state.shape == (1, 3 * agent.config.frames, 64, 64)
    obs = env.step(action)[0]
    np.testing.assert_allclose(
        agent.predict(obs, state, np.array([False]))[0],
        loaded.predict(obs, state2, np.array([False]))[0],
        rtol=1e-6,
    )
    with pytest.raises(FileNotFoundError, match="not a saved HILP agent"):
        HILP.load(tmp_path / "nothing")
    with pytest.raises(ValueError, match="domain"):
        HILP.load(path, env="cheetah-run")


def test_the_cli_trains_from_the_same_pretraining(hilp_run, tmp_path):
    from founder_gym.cli.main import main

    agent, _, data, root = hilp_run
    out = tmp_path / "hilp-cli"
    args = ["baseline", "hilp", "--dataset", str(data), "--task", "reach-top-left"]
    args += ["--preset", "tiny", "--pretrain-dir", str(root / "pre"), "--out", str(out)]
    assert main(args) == 0
    cli = HILP.load(out, env="reach")
    assert cli.meta["prompt"] == get_task("reach-top-left").prompt
    assert cli.meta["steps"] == agent.meta["steps"]
    assert cli.meta["pretrain_dir"] == str(root / "pre")
    assert any((out / "tb").iterdir())


def test_bad_inputs_raise_clear_errors(hilp_run, tmp_path):
    agent, vlm, data, root = hilp_run
    with pytest.raises(TypeError, match="prompt must be a str"):
        agent.learn(data, 3)
    with pytest.raises(DatasetError, match="domain 'reach'"):
        HILP("cheetah", vlm=vlm, preset="tiny", pretrain_dir=root / "pre").learn(data, "run")
    with pytest.raises(ValueError, match="expectile must be in"):
        preset("tiny", expectile=1.5)
    with pytest.raises(ValueError, match="feature_type"):
        preset("tiny", feature_type="pairs")
    with pytest.raises(ValueError, match="intrinsic_reward"):
        preset("tiny", intrinsic_reward="next")
    with pytest.raises(ValueError, match="actor_loss"):
        preset("tiny", actor_loss="sac")
    with pytest.raises(ValueError, match=r"inference_ridge must be >= 0, got -0\.1"):
        preset("tiny", inference_ridge=-0.1)
    with pytest.raises(RuntimeError, match="no policy yet"):
        HILP("reach", vlm=vlm).predict(np.zeros((64, 64, 3), np.uint8))

    discrete = tmp_path / "discrete-v0"
    writer = DatasetWriter.open(discrete, "crafter", 16, gym.spaces.Discrete(4))
    writer.write(
        Episode(
            images=np.zeros((5, 16, 16, 3), np.uint8),
            actions=np.zeros(4, np.int64),
            terminated=False,
            states=np.zeros((5, 1), np.float32),
            source={"policy": "random"},
        )
    )
    with pytest.raises(DatasetError, match="continuous"):
        pretrain(OfflineDataset(discrete), preset("tiny"), tmp_path / "pre-discrete")


def test_batches_pair_each_state_with_its_next_frame_and_a_later_goal(hilp_run):
    _, _, data, _ = hilp_run
    dataset = OfflineDataset(data)
    sampler = TransitionSampler(dataset, frames=3, discount=0.9, p_trajectory_goal=1.0)
    batch = sampler.sample(16)
    assert batch.obs.shape == (16, 9, 64, 64) and batch.action.shape == (16, 2)
    assert torch.equal(batch.obs[:, 3:], batch.next_obs[:, :6])  # one frame on
    assert not batch.at_goal.any()  # goals of the same episode lie strictly later
    episodes, steps = sampler.locate(200)
    assert (steps < dataset.lengths[episodes]).all()


def test_regressed_latents_lie_on_the_sphere_under_bf16_autocast():
    """The latents that regress a batch state's reward solve with ``pinv`` in float32: the
    small preset trains under bf16 autocast on CPUs that have it, and pinv takes no bf16.
    Latents lie on the sphere of radius ``sqrt(d)``."""
    from founder_gym.baselines.hilp_pretrain import _latents

    config = preset("tiny", mix_ratio=1.0)
    features = torch.randn(32, config.latent_dim)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        z = _latents(None, features, config)
    assert z.shape == (32, config.latent_dim) and z.dtype == torch.float32
    radius = torch.full((32,), config.latent_dim**0.5)
    assert torch.allclose(z.norm(dim=-1), radius, atol=1e-4)


def test_the_latent_ridge_keeps_off_the_directions_phi_barely_spans():
    """Features with one direction of tiny variance that carries a little of the reward: the
    plain fit weights it most, the ridge keeps the latent on the wide directions."""
    g = torch.Generator().manual_seed(0)
    phi = torch.randn(2000, 3, generator=g, dtype=torch.float64) * torch.tensor([1.0, 1.0, 0.01])
    r = phi[:, 0] + 0.5 * phi[:, 1] + 0.05 * phi[:, 2] / 0.01
    plain = ridge_solution(phi, r, 0.0)
    assert torch.allclose(plain, torch.linalg.lstsq(phi, r[:, None]).solution[:, 0])
    assert plain.abs().argmax() == 2  # 5.0 on the narrow direction
    ridged = ridge_solution(phi, r, 0.1)
    assert ridged.abs().argmax() == 0 and ridged[2].abs() < 0.1 * ridged[0].abs()
    np.testing.assert_allclose(ridged[1] / ridged[0], 0.5, rtol=0.05)  # wide ratio kept
