"""``reward-eval`` end to end on the toy reach task (tiny preset, cut budgets): one policy
per method for one prompt, each rolled out in the env, every method's reward (GenRL's and
GenRL-TempD's sequence rewards included) scored on every test trajectory.

The checks are the protocol's, not the numbers' quality (the budgets are far too small to
learn): the rollouts' ground truth is the env's own (``evaluate`` of the same policy gives
the same returns), the table is the metrics of the per-trajectory means it records, and
the JSON and Markdown land in ``RUN/reward_eval/``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from founder_gym.agents.founder import Founder
from founder_gym.data.collect import collect
from founder_gym.data.recipes import Part
from founder_gym.eval.reward_metrics import reward_consistency
from founder_gym.methods import METHODS
from founder_gym.tasks import get_task

ENV = {"image_size": 32, "point_radius": 0.35}
TASK = "reach-top-left"
EPISODES, STEPS = 3, 24
BUDGETS = {"wm": 30, "mapping": 30, "distance": 30, "aligner": 30, "behavior": 10}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("reward-eval")
    data = root / "reach-v0"
    parts = [Part("random", "reach-center", 1000)]
    collect("reach", parts, data, image_size=32, progress=False, env_kwargs=ENV)
    agents = {}
    for reward in METHODS:
        agent = Founder(
            "reach",
            vlm="mini",
            preset="tiny",
            reward=reward,
            run_dir=root / "run",
            progress=False,
            stage_steps=BUDGETS,
        )
        agent.learn(data, get_task(TASK).prompt)
        agents[reward] = agent
    return root / "run", agents


def test_reward_eval_scores_every_methods_test_episodes(run):
    from founder_gym.cli.main import main
    from founder_gym.eval.evaluate import evaluate

    root, agents = run
    argv = ["reward-eval", str(root), "--task", TASK, "--episodes", str(EPISODES)]
    argv += ["--max-steps", str(STEPS), "--env-kwargs", json.dumps({"point_radius": 0.35})]
    assert main(argv) == 0
    result = json.loads((root / "reward_eval" / f"{TASK}.json").read_text())
    table = (root / "reward_eval" / f"{TASK}.md").read_text()

    # one policy per method, each tested on EPISODES episodes; every reward scored
    assert sorted(p["reward"] for p in result["policies"]) == sorted(METHODS)
    assert len(result["trajectories"]) == len(METHODS) * EPISODES
    assert set(result["methods"]) == set(METHODS) and not result["skipped"]
    for row in result["methods"].values():
        assert f"| {row['title']} |" in table

    # the ground truth is the env's: the same policy under `evaluate` earns the same returns
    for reward, agent in agents.items():
        ours = [t for t in result["trajectories"] if t["reward"] == reward]
        assert [t["steps"] for t in ours] == [STEPS] * EPISODES
        check = evaluate(
            agent, get_task(TASK).env_id, n_episodes=EPISODES, env_kwargs=ENV, max_steps=STEPS
        )
        np.testing.assert_allclose(
            [t["true_mean"] * t["steps"] for t in ours], check["returns"], rtol=1e-5
        )

    # the table is the metrics of the recorded per-trajectory means, for every method
    true = np.array([t["true_mean"] for t in result["trajectories"]])
    for name, row in result["methods"].items():
        pseudo = np.array([t["pseudo_mean"][name] for t in result["trajectories"]])
        assert np.isfinite(pseudo).all() and pseudo.std() > 0, name
        expected = reward_consistency(true, pseudo).as_dict()
        for key, value in expected.items():
            assert row[key] == pytest.approx(value, nan_ok=True), (name, key)
        assert 0 <= row["regret_at_1"] <= true.max() - true.min()


def test_reward_eval_refuses_a_prompt_without_policies(run):
    from founder_gym.eval.reward_eval import reward_eval

    root, _ = run
    with pytest.raises(FileNotFoundError, match="no trained policy for the prompt"):
        reward_eval(root, TASK, prompt="a prompt nobody trained for", progress=False)
