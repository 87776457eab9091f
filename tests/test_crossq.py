"""CrossQ experts: batch renormalisation, the learner's update, a tiny run on the toy reach
task, and its checkpoints across a resume."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch
from safetensors.torch import load_file

from founder_gym.experts.config import ExpertConfig, task_config
from founder_gym.experts.crossq import BatchRenorm, CrossQ
from founder_gym.experts.sac import Batch
from founder_gym.experts.train import train_expert

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::DeprecationWarning")


def test_batch_renorm_normalises_then_corrects_towards_its_running_statistics():
    torch.manual_seed(0)
    norm = BatchRenorm(members=2, features=3, rate=0.5, r_max=3.0, d_max=5.0, warmup=1)
    x = torch.randn(2, 64, 3) * 4.0 + 10.0
    y = norm(x)  # warm-up call: plain batch normalisation
    assert torch.allclose(y.mean(1), torch.zeros(2, 3), atol=1e-4)
    assert torch.allclose(y.std(1, unbiased=False), torch.ones(2, 3), atol=1e-3)
    # the running statistics went half the way from (0, 1) to the batch's
    assert torch.allclose(norm.running_mean, 0.5 * x.mean(1, keepdim=True), atol=1e-4)
    assert int(norm.calls) == 1
    # after the warm-up the same batch is shifted towards the running mean: d > 0 here,
    # clipped at d_max
    shifted = norm(x)
    assert torch.all(shifted.mean(1) > 0.5) and torch.all(shifted.mean(1) <= 5.0 + 1e-4)
    # evaluation mode: the running statistics alone, the batch plays no part
    norm.eval()
    one = norm(x[:, :1])
    assert torch.allclose(one, norm(x)[:, :1])
    with pytest.raises(AssertionError):
        torch.testing.assert_close(one, norm(x[:, :1] + 1.0))


def test_crossq_update_has_no_target_critics_and_delays_the_actor():
    config = task_config("reach-center", "tiny", algorithm="crossq", critic_hidden=(32, 32))
    assert (config.policy_delay, config.adam_beta1, config.critic_lr) == (3, 0.5, 1e-3)
    learner = CrossQ(4, 2, config)
    assert not any(name.startswith("critic_target") for name in learner.state_dict())
    state, action = torch.randn(16, 4), torch.rand(16, 2) * 2 - 1
    batch = Batch(state, action, torch.randn(16), torch.randn(16, 4), torch.ones(16))
    actor_before = [p.clone() for p in learner.actor.parameters()]

    def actor_unchanged() -> bool:
        now = learner.actor.parameters()
        return all(torch.equal(a, b) for a, b in zip(actor_before, now, strict=True))

    first = learner.update(batch)  # the first and second critic updates leave the actor
    learner.update(batch)
    assert "actor_loss" not in first
    assert actor_unchanged()
    third = learner.update(batch)
    assert "actor_loss" in third and int(learner.critic_updates) == 3
    assert not actor_unchanged()
    assert learner.critic.training  # left in training mode for the next critic step


def test_tiny_crossq_expert_beats_random_on_reach_and_resumes(tmp_path):
    run = tmp_path / "run"
    config = task_config("reach-bottom-right", "tiny", algorithm="crossq", critic_hidden=(64, 64))
    half = train_expert("reach-bottom-right", run, replace(config, steps=1_000), progress=False)
    assert half.steps == 1_000
    saved = load_file(str(run / "checkpoint" / "sac.safetensors"))
    assert int(saved["critic_updates"]) == 1_000 - config.learning_starts
    assert "critic.norms.0.running_mean" in saved
    report = train_expert("reach-bottom-right", run, config, progress=False)
    assert report.steps == 3_000
    saved = load_file(str(run / "checkpoint" / "sac.safetensors"))
    assert int(saved["critic_updates"]) == 3_000 - config.learning_starts
    assert report.eval_normalized is not None and report.eval_normalized > 0.6  # random is 0
    summary = (run / "summary.json").read_text()
    assert '"algorithm": "crossq"' in summary


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("policy_delay", 0, "policy_delay must be a positive int"),
        ("adam_beta1", 1.0, "adam_beta1 must be in"),
        ("renorm_rate", 0.0, "renorm_rate in"),
        ("critic_hidden", (), "critic_hidden must be positive layer sizes"),
    ],
)
def test_crossq_config_errors_name_the_value(field, value, message):
    with pytest.raises(ValueError, match=message):
        ExpertConfig(algorithm="crossq", **{field: value})


def test_an_unknown_algorithm_is_refused_by_name():
    with pytest.raises(ValueError, match="unknown expert algorithm 'td3'"):
        task_config("reach-center", "tiny", algorithm="td3")


def test_a_task_brings_its_learner_and_an_override_or_another_preset_wins():
    stand = task_config("stickman-stand")  # the shipped stand expert's settings
    assert (stand.algorithm, stand.policy_delay, stand.train_stand_power) == ("crossq", 3, 3.0)
    assert task_config("walker-run").algorithm == "sac"
    assert task_config("stickman-run").algorithm == "crossq"
    assert task_config("stickman-stand", "tiny").algorithm == "sac"
    sac = task_config("stickman-stand", algorithm="sac")
    assert (sac.algorithm, sac.policy_delay, sac.adam_beta1) == ("sac", 1, 0.9)
