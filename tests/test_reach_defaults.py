"""FOUNDER with the defaults a user gets: the README's toy commands, nothing set by hand.

A 20k-step random reach dataset from the CLI, the shipped mini VLM, ``preset="tiny"``, the
reach env's default rendering, and prompts worded as no task-table row words them. The
policies must end their episodes nearer the prompted corner than a random policy, and every
pretraining stage must report itself healthy.
"""

from __future__ import annotations

import pytest

from founder_gym.agents.founder import Founder
from founder_gym.cli.main import main
from founder_gym.eval.doctor import run_health
from founder_gym.tasks import TASKS
from tests.reach_rollouts import final_distance as reach_final_distance

# target -> a wording of it that is in no task-table prompt (checked below)
PROMPTS = {
    "top-left": "send it over to the upper-left corner, please",
    "bottom-right": "I want the point down at the lower right",
}
EPISODES, STEPS = 6, 60


@pytest.fixture(scope="module")
def defaults_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("defaults")
    data = root / "DS"
    args = ["collect", "reach", "--policy", "random", "--steps", "20000", "--out", str(data)]
    assert main(args) == 0
    agent = Founder("founder/reach-top-left-v0", vlm="mini", preset="tiny", run_dir=root / "RUN")
    agent.progress = False
    agent.pretrain(data)
    return agent, data


def final_distance(agent, target: str, seed: int = 3) -> float:
    """Mean distance to ``target`` after ``STEPS`` steps (``agent`` None: uniform random)."""
    return reach_final_distance(agent, target, EPISODES, STEPS, seed)


def test_prompts_are_not_the_task_tables():
    table = {t.prompt.lower() for t in TASKS.values()}
    assert not table & {p.lower() for p in PROMPTS.values()}


def test_every_pretraining_stage_is_healthy(defaults_run):
    agent, _ = defaults_run
    health = {h.stage.split(" ")[0]: h for h in run_health(agent.run)}
    for stage in ("world", "aligner", "mapping", "distance"):
        assert health[stage].healthy, health[stage]


@pytest.mark.parametrize("target", sorted(PROMPTS))
def test_a_paraphrased_prompt_reaches_its_corner(defaults_run, target):
    agent, _ = defaults_run
    agent.learn_prompt(PROMPTS[target])
    by_prompt = final_distance(agent, target)
    random = final_distance(None, target)
    assert by_prompt < 0.6 * random, (target, by_prompt, random)
