"""The ``paper`` preset's gradient-step budgets are the paper's: 500K for each pretrained
component, 50K behaviour updates, 100K in the Minecraft-like domains."""

from __future__ import annotations

import pytest

from founder_gym.agents.founder import Founder
from founder_gym.agents.stages import preset
from founder_gym.behavior.config import MINECRAFT_LIKE_DOMAINS
from founder_gym.behavior.config import preset as behavior_preset

PRETRAINED = 500_000


@pytest.mark.parametrize("domain", [None, "cheetah", "walker", "kitchen", "reach"])
def test_paper_budgets(domain):
    config = preset("paper", domain=domain)
    assert config.wm_train.steps == PRETRAINED
    assert config.mapping.steps == PRETRAINED  # also GenRL's connector, WM-CLIP's reverse map
    assert config.distance.steps == PRETRAINED
    assert config.aligner.steps == PRETRAINED
    assert config.behavior.steps == 50_000


@pytest.mark.parametrize("domain", ["crafter", "minedojo"])
def test_paper_behaviour_budget_of_minecraft_like_domains(domain):
    assert domain in MINECRAFT_LIKE_DOMAINS
    assert preset("paper", domain=domain).behavior.steps == 100_000
    assert preset("paper", domain=domain).wm_train.steps == PRETRAINED
    # where the agent knows its domain, it gets the domain's budget; an explicit one wins
    assert Founder(domain, preset="paper").config().behavior.steps == 100_000
    assert Founder("cheetah", preset="paper").config().behavior.steps == 50_000
    steps = {"behavior": 7}
    assert Founder(domain, preset="paper", stage_steps=steps).config().behavior.steps == 7
    assert behavior_preset("paper", domain=domain, steps=3).steps == 3
    # the other presets keep one budget for every domain
    assert preset("small", domain=domain).behavior.steps == preset("small").behavior.steps
