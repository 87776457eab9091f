"""FOUNDER with the defaults a user gets: the README's toy commands, nothing set by hand.

A 20k-step random reach dataset from the CLI, the shipped mini VLM, ``preset="tiny"``, the
reach env's default rendering, and prompts worded as no task-table row words them. The
policies must end their episodes nearer the prompted corner than a random policy, and every
pretraining stage must report itself healthy.
"""

from __future__ import annotations

import numpy as np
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


CORNERS = ("center", "top-left", "top-right", "bottom-left", "bottom-right")


def test_one_universal_policy_reaches_every_prompted_corner(defaults_run, tmp_path):
    """One universal agent, the five corners' prompts in one vector evaluate (each env told
    its own through its reset options): every episode ends nearer its own corner than the
    random policy's episodes do on average."""
    from founder_gym.envs.reach import TARGETS
    from founder_gym.eval.evaluate import evaluate
    from founder_gym.tasks import get_task

    agent, data = defaults_run
    universal = Founder("reach", vlm="mini", preset="tiny", run_dir=agent.run, progress=False)
    universal.learn(data)
    assert universal.kind == "universal"
    prompts = [get_task(f"reach-{c}").prompt for c in CORNERS]
    result = evaluate(universal, "founder/reach-center-v0", prompt=prompts, n_episodes=5, seed=3)
    assert result["prompt"] == prompts
    ends = np.asarray(result["final_state"])[:, :2]
    rng = np.random.default_rng(0)

    class Uniform:
        def predict(self, obs, state, start, deterministic):
            return rng.uniform(-1, 1, (len(obs["image"]), 2)).astype(np.float32), None

    random = np.asarray(
        evaluate(Uniform(), "founder/reach-center-v0", n_episodes=10)["final_state"]
    )
    for corner, end in zip(CORNERS, ends, strict=True):
        target = np.asarray(TARGETS[corner])
        baseline = np.linalg.norm(random[:, :2] - target, axis=1).mean()
        assert np.linalg.norm(end - target) < baseline, (corner, end, baseline)

    # saved and loaded, it is still universal and acts the same
    loaded = Founder.load(universal.save(tmp_path / "universal"), progress=False)
    assert loaded.kind == "universal" and "universal" in repr(loaded)
    again = evaluate(loaded, "founder/reach-center-v0", prompt=prompts, n_episodes=5, seed=3)
    np.testing.assert_allclose(again["final_state"], result["final_state"], atol=1e-5)
