"""The speed work's batched and split forms compute what the plain forms compute: the RSSM
scan against step-by-step posteriors, the inverse-CDF categorical sampler, recomputed conv
activations, and the goal-split first layers of the actor, critic and distance predictor."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from founder_gym.behavior.config import preset as behavior_preset
from founder_gym.behavior.networks import Actor, Critic
from founder_gym.grounding.config import DistanceConfig
from founder_gym.grounding.distance import TemporalDistance
from founder_gym.worldmodel import WorldModel, preset
from founder_gym.worldmodel.config import POSTERIORS
from founder_gym.worldmodel.rssm import State


@pytest.mark.parametrize("posterior", POSTERIORS)
def test_observe_equals_the_step_by_step_posterior(posterior):
    torch.manual_seed(0)
    config = replace(preset("tiny", image_size=32).model, posterior=posterior)
    model = WorldModel(config, 3, "fp32")
    rssm = model.rssm
    batch, steps = 3, 7
    embed = torch.randn(batch, steps, model.encoder.out_size)
    actions = torch.randn(batch, steps, 3)
    first = torch.zeros(batch, steps, dtype=torch.bool)
    first[:, 0] = first[1, 4] = True
    post, prior = rssm.observe(embed, actions, first, sample=False)
    state, posts, priors = rssm.initial(batch), [], []
    for t in range(steps):
        state, p = rssm.obs_step(state, actions[:, t], embed[:, t], first[:, t], sample=False)
        posts.append(state)
        priors.append(p)
    want_post, want_prior = State.stack(posts), State.stack(priors)
    for got, want in (
        (post.deter, want_post.deter),
        (post.stoch, want_post.stoch),
        (post.logits, want_post.logits),
        (prior.logits, want_prior.logits),
    ):
        torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)


def test_inverse_cdf_samples_follow_the_probabilities_and_the_generator():
    rssm = WorldModel(preset("tiny", image_size=32).model, 3, "fp32").rssm
    probs = torch.tensor([0.1, 0.6, 0.0, 0.3])
    logits = probs.clamp_min(1e-12).log().expand(20_000, 1, 4)
    gen = torch.Generator().manual_seed(5)
    onehot = rssm._sample(logits, True, gen).reshape(-1, 4)
    assert torch.all(onehot.sum(-1) == 1)
    torch.testing.assert_close(onehot.mean(0), probs, atol=0.012, rtol=0)
    again = rssm._sample(logits, True, torch.Generator().manual_seed(5)).reshape(-1, 4)
    assert torch.equal(again, onehot)
    assert onehot[:, 2].sum() == 0  # a class of probability 0 is never drawn


def test_recomputed_activations_give_the_same_loss_and_gradients():
    torch.manual_seed(0)
    p = preset("tiny", image_size=32)
    model = WorldModel(p.model, 3, "fp32")
    batch = {
        "image": torch.randint(0, 256, (2, 5, 32, 32, 3), dtype=torch.uint8),
        "action": torch.randn(2, 5, 3),
        "is_first": torch.zeros(2, 5, dtype=torch.bool),
        "is_terminal": torch.zeros(2, 5, dtype=torch.bool),
    }
    grads = []
    for recompute in (False, True):
        model.recompute = recompute
        model.zero_grad()
        torch.manual_seed(1)
        loss, _, _ = model.loss(batch)
        loss.backward()
        grads.append((loss.detach(), [q.grad.clone() for q in model.parameters()]))
    torch.testing.assert_close(grads[1][0], grads[0][0])
    for a, b in zip(grads[0][1], grads[1][1], strict=True):
        torch.testing.assert_close(b, a, atol=1e-5, rtol=1e-4)


def test_goal_split_layers_equal_the_concatenated_input():
    torch.manual_seed(0)
    config = behavior_preset("tiny")
    feat, goal = torch.randn(6, 10), torch.randn(6, 10)
    actor = Actor(20, 4, config)
    whole = actor(torch.cat([feat, goal], -1), deterministic=True)
    split = actor.act_split(feat, actor.goal_part(goal), deterministic=True)
    for a, b in zip(whole, split, strict=True):
        torch.testing.assert_close(b, a, atol=1e-5, rtol=1e-5)
    critic = Critic(20, config)
    torch.nn.init.normal_(critic.net[-1].weight)
    states = torch.randn(6, 5, 10)
    whole = critic.logits(torch.cat([states, goal[:, None].expand(-1, 5, -1)], -1))
    torch.testing.assert_close(
        critic.logits_split(states, critic.goal_part(goal)), whole, atol=1e-5, rtol=1e-5
    )
    distance = TemporalDistance(10, DistanceConfig(units=16, layers=2))
    reached = torch.randn(6, 5, 10)[:, ::2]  # a strided view, as the imagined states are
    flat = distance(reached.reshape(-1, 10), goal.repeat_interleave(3, 0)).reshape(6, 3)
    torch.testing.assert_close(distance(reached, goal[:, None]), flat, atol=1e-5, rtol=1e-5)
