"""FOUNDER end to end on the toy reach task: prompts in, a policy that reaches the corner.

Everything is real and tiny: a small reach dataset collected at 32x32, a mini VLM trained
here on captioned clips of it (so the VLM-identity checks have a second VLM), then every
FOUNDER stage at the tiny preset. ``tests/test_reach_defaults.py`` runs the user's defaults.
"""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import founder_gym
from founder_gym.agents.founder import Founder, prompt_key
from founder_gym.agents.stages import preset as stage_preset
from founder_gym.data.collect import collect
from founder_gym.data.recipes import Part
from founder_gym.tasks import get_task, resolve_domain
from founder_gym.vlm import load_vlm
from founder_gym.vlm.mini import MiniConfig
from founder_gym.vlm.train_mini import MiniTrainConfig, train_mini
from tests.reach_rollouts import final_distance as reach_final_distance

ENV = {"image_size": 32, "point_radius": 0.35}
TASK = "reach-top-left"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("founder")
    data = root / "reach-v0"
    collect(
        "reach",
        [Part("random", "reach-center", 3000)],
        data,
        image_size=32,
        progress=False,
        env_kwargs=ENV,
    )
    from founder_gym.data.dataset import OfflineDataset

    weights = train_mini(
        [OfflineDataset(data)],
        root / "mini.safetensors",
        MiniConfig(dim=64, image_size=32, channels=(8, 16, 32)),
        MiniTrainConfig(steps=400, batch_size=32),
        progress=False,
    )
    vlm = load_vlm("mini", weights=weights)
    config = stage_preset("tiny", 32)
    agent = Founder(
        "reach", vlm=vlm, preset="tiny", run_dir=root / "run", progress=False, config=config
    )
    agent.pretrain(data)
    return agent, data, root


def corner_video(size=32):
    env = gym.make(get_task(TASK).env_id, **ENV).unwrapped
    env.reset(seed=0)
    env.position = np.array([-0.8, 0.55])
    frames = []
    for _ in range(8):
        env.step(env.expert_action())
        frames.append(env._image())
    return np.stack(frames)


def final_distance(agent, episodes=4, steps=60, seed=0):
    return reach_final_distance(agent, "top-left", episodes, steps, seed, ENV)


def test_prompts_give_policies_that_reach_the_corner(trained, tmp_path):
    agent, _, _ = trained
    random = final_distance(None)
    agent.learn_prompt(corner_video())
    by_video = final_distance(agent)
    agent.learn_prompt(get_task(TASK).prompt)
    by_text = final_distance(agent)
    behaviour = sorted(p.name for p in (agent.run / "behavior").iterdir())
    assert len(behaviour) == 2 and all(name.endswith("-seed0") for name in behaviour)
    assert by_video < 0.6 * random, (by_video, random)
    assert by_text < 0.6 * random, (by_text, random)

    path = agent.save(tmp_path / "agent")
    loaded = Founder.load(path, env=get_task(TASK).env_id, progress=False)
    obs = gym.make(get_task(TASK).env_id, **ENV).reset(seed=3)[0]
    a1, s1 = agent.predict(obs, deterministic=True)
    a2, s2 = loaded.predict(obs, deterministic=True)
    np.testing.assert_allclose(a1, a2)
    for _ in range(3):
        a1, s1 = agent.predict(obs, s1, np.zeros(1, bool), deterministic=True)
        a2, s2 = loaded.predict(obs, s2, np.zeros(1, bool), deterministic=True)
        np.testing.assert_allclose(a1, a2)
    with pytest.raises(ValueError, match="domain 'reach', not 'cheetah'"):
        Founder.load(path, env="cheetah")


def test_stages_are_reused_and_bad_inputs_raise(trained):
    agent, data, root = trained
    wm_state = (root / "run" / "wm" / "checkpoint" / "state.json").read_text()
    agent.pretrain(data)  # every stage is done: nothing retrains
    assert (root / "run" / "wm" / "checkpoint" / "state.json").read_text() == wm_state
    # Another behaviour seed shares the pretraining; another preset may not.
    Founder(
        "reach", vlm=agent.vlm, preset="tiny", run_dir=agent.run, seed=1, config=agent._config
    ).pretrain(data)
    assert (root / "run" / "wm" / "checkpoint" / "state.json").read_text() == wm_state
    with pytest.raises(ValueError, match="preset='tiny', this agent has 'small'"):
        Founder("reach", vlm=agent.vlm, preset="small", run_dir=agent.run).pretrain(data)
    with pytest.raises(TypeError, match="got int"):
        agent.goal_embedding(3)
    with pytest.raises(ValueError, match="empty"):
        agent.goal_embedding("  ")
    with pytest.raises(ValueError, match="uint8"):
        agent.goal_embedding(np.zeros((8, 32, 32), np.uint8))
    with pytest.raises(ValueError, match="neither a domain"):
        Founder("kettle-world")
    with pytest.raises(ValueError, match="reward"):
        Founder("reach", reward="l2")
    with pytest.raises(FileNotFoundError, match="not a saved FOUNDER agent"):
        Founder.load(root / "nothing")
    other = load_vlm("mini", weights=root / "mini.safetensors")
    assert resolve_domain("founder/reach-top-left-v0") == "reach"
    assert prompt_key("Reach the top left!").startswith("reach-the-top-left-")
    assert other.identity == agent.vlm_identity


def test_loading_checks_the_vlm_the_format_and_every_file(trained, tmp_path, capsys):
    from safetensors.torch import load_file, save_file

    from founder_gym.cli.main import main
    from founder_gym.common.errors import CheckpointError

    agent, _, root = trained
    agent.learn_prompt(get_task(TASK).prompt)  # trained before: nothing retrains
    saved = agent.save(tmp_path / "agent")
    same = load_vlm("mini", weights=root / "mini.safetensors")
    assert Founder.load(saved, vlm=same, progress=False).vlm_identity == agent.vlm_identity
    shipped = load_vlm("mini")  # the embedded weights: another identity
    assert shipped.identity != agent.vlm_identity
    with pytest.raises(ValueError, match="grounded in VLM"):
        Founder.load(saved, vlm=shipped, progress=False)

    def copy(name):
        import shutil

        return Path(shutil.copytree(saved, tmp_path / name))

    meta_of = lambda p: json.loads((p / "agent.json").read_text())  # noqa: E731
    future = copy("future")
    (future / "agent.json").write_text(json.dumps({**meta_of(future), "format": 99}))
    with pytest.raises(CheckpointError, match="format 99"):
        Founder.load(future)
    unknown = copy("unknown-field")
    meta = meta_of(unknown)
    meta["behavior"]["horizon_typo"] = 3
    (unknown / "agent.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="unknown BehaviorConfig field 'horizon_typo'"):
        Founder.load(unknown)
    wrong = copy("wrong-shape")
    weights = load_file(str(wrong / "behavior.safetensors"))
    key = next(k for k, v in weights.items() if v.ndim == 2)
    weights[key] = torch.zeros(weights[key].shape[0] + 1, weights[key].shape[1])
    save_file(weights, str(wrong / "behavior.safetensors"))
    with pytest.raises(CheckpointError, match=rf"behavior.safetensors: key '{re.escape(key)}'"):
        Founder.load(wrong)
    capsys.readouterr()
    assert main(["evaluate", str(wrong), "--task", TASK, "--episodes", "1"]) == 2
    out = capsys.readouterr().out.strip()
    assert out.startswith("error:") and key in out and "Traceback" not in out


def test_a_larger_step_budget_is_trained_on_resume(trained, tmp_path, caplog):
    import shutil

    from founder_gym.common.training_state import read_state
    from founder_gym.grounding.train import train_distance

    agent, _, _ = trained
    wm = Path(shutil.copytree(agent.run / "wm", tmp_path / "wm"))
    done = int(read_state(wm / "grounding" / "distance")["step"])
    config = replace(agent.config(32).distance, steps=done + 20)
    with caplog.at_level("WARNING", logger="founder_gym"):
        train_distance(wm, config, resume=True, progress=False)
    assert int(read_state(wm / "grounding" / "distance")["step"]) == done + 20
    assert f"step budget {done} -> {done + 20}" in caplog.text
    stored = json.loads((wm / "grounding" / "distance" / "config.json").read_text())
    assert stored["config"]["steps"] == done + 20


def test_grounding_trained_on_an_earlier_world_model_is_refused(trained, tmp_path):
    import shutil

    from founder_gym.agents.stages import world_model_config
    from founder_gym.common.errors import CheckpointError
    from founder_gym.common.training_state import read_state
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.grounding.train import load_distance, load_mapping, train_distance
    from founder_gym.worldmodel.trainer import train_world_model

    agent, data, _ = trained
    wm = Path(shutil.copytree(agent.run / "wm", tmp_path / "wm"))
    config = agent.config(32)
    done = int(read_state(wm)["step"])
    load_distance(wm)  # trained on this step: accepted
    train_world_model(
        OfflineDataset(data),
        wm,
        world_model_config(config, "founder"),
        config.wm_train,
        resume=True,
        steps=done + 2,
        progress=False,
        evaluate_at_end=False,
    )
    message = f"at step {done}, which is now at step {done + 2}"
    with pytest.raises(CheckpointError, match=message):
        load_distance(wm)
    with pytest.raises(CheckpointError, match=message):
        load_mapping(wm, agent.vlm.identity)
    before = (wm / "grounding" / "distance" / "config.json").read_text()
    with pytest.raises(CheckpointError, match=message):
        train_distance(wm, config.distance, resume=True, progress=False)
    assert (wm / "grounding" / "distance" / "config.json").read_text() == before


def test_a_run_refuses_another_dataset(trained, tmp_path):
    from founder_gym.data.storage import DatasetError

    agent, data, _ = trained
    other = tmp_path / "another-reach"
    part = Part("random", "reach-center", 300)
    collect("reach", [part], other, image_size=32, progress=False, env_kwargs=ENV)
    fresh = Founder("reach", vlm=agent.vlm, preset="tiny", run_dir=agent.run, config=agent._config)
    with pytest.raises(DatasetError, match="another dataset") as error:
        fresh.pretrain(other)
    assert str(data.resolve()) in str(error.value) and str(other) in str(error.value)
    assert "run_dir" in str(error.value)


def test_temporal_distance_ranks_states_nearer_the_goal_higher(trained):
    agent, data, _ = trained
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.grounding.train import load_distance, load_mapping, load_states

    run = agent.run / "wm"
    states, _, _ = load_states(run)
    mapping = load_mapping(run, agent.vlm_identity)
    distance = load_distance(run)
    goal = mapping.goal(agent.goal_embedding(corner_video()))
    dataset = OfflineDataset(data)
    pos = np.concatenate([dataset.privileged(i)["state"][:, :2] for i in range(len(dataset))])
    gap = np.linalg.norm(pos - np.array([-0.7, 0.7]), axis=1)
    feats = states.features(torch.arange(len(states)), sample=False)
    with torch.no_grad():
        reward = -distance(feats, goal.expand_as(feats)).numpy()
    assert reward[gap < 0.4].mean() > reward[gap > 1.2].mean() + 0.1


def _baseline(agent, root, reward):
    """A baseline agent sharing ``agent``'s pretrained stages."""
    return Founder(
        "reach",
        vlm=agent.vlm,
        preset="tiny",
        run_dir=root / "run",
        progress=False,
        config=agent._config,
        reward=reward,
    )


def test_wm_clip_baseline_on_the_same_pretraining(trained, tmp_path):
    agent, data, root = trained
    baseline = _baseline(agent, root, "wm_clip")
    baseline.learn(data, get_task(TASK).prompt)  # adds only the reverse map and the policy
    assert (root / "run" / "wm" / "grounding" / f"reverse-{agent.vlm_identity}").is_dir()
    assert final_distance(baseline) < 0.6 * final_distance(None)
    loaded = Founder.load(baseline.save(tmp_path / "clip"), progress=False)
    obs = gym.make(get_task(TASK).env_id, **ENV).reset(seed=5)[0]
    np.testing.assert_allclose(
        baseline.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0]
    )


def test_one_evaluation_for_founder_and_random(trained, tmp_path):
    import founder_gym
    from founder_gym.agents.random_agent import RandomPolicy

    agent, _, _ = trained
    agent.learn_prompt(corner_video())  # done before: resumes at its last step, no training
    env_id = get_task(TASK).env_id
    a = founder_gym.evaluate(agent, env_id, n_episodes=3, env_kwargs=ENV, video_dir=tmp_path)
    b = founder_gym.evaluate(agent, env_id, n_episodes=3, env_kwargs=ENV)
    assert a["returns"] == b["returns"] and len(a["normalized"]) == 3
    assert a["video"] and (tmp_path / "reach-top-left-seed0.gif").exists()
    space = gym.make(env_id).action_space
    r1 = founder_gym.evaluate(RandomPolicy(space, 1), env_id, n_episodes=3, env_kwargs=ENV)
    r2 = founder_gym.evaluate(RandomPolicy(space, 1), env_id, n_episodes=3, env_kwargs=ENV)
    assert r1["returns"] == r2["returns"]
    assert a["mean_normalized"] > r1["mean_normalized"]
    with pytest.raises(ValueError, match="n_episodes"):
        founder_gym.evaluate(agent, env_id, n_episodes=0)


def test_genrl_tempd_trains_on_genrls_own_world_model(trained):
    """GenRL's family gets its own world model in the run (observation-only posterior), with
    its connector and stochastic-state distance on it; FOUNDER's world model is untouched."""
    from founder_gym.worldmodel.checkpoint import read_run_config

    agent, data, root = trained
    founder_wm = read_run_config(root / "run" / "wm")
    baseline = _baseline(agent, root, "genrl_tempd")
    baseline.learn(data, corner_video())
    own = root / "run" / "wm-genrl"
    assert read_run_config(own)["model"]["posterior"] == "observation"
    assert founder_wm["model"]["posterior"] == "history"
    assert read_run_config(root / "run" / "wm") == founder_wm
    assert (own / "grounding" / f"connector-{agent.vlm_identity}").is_dir()
    assert (own / "grounding" / "distance-stoch").is_dir()
    assert not (own / "grounding" / "distance").exists()  # TempD needs only its own
    assert baseline.parts.wm.config.posterior == "observation"
    assert final_distance(baseline) < 0.8 * final_distance(None)


def test_genrl_on_its_own_world_model_and_the_ablation_on_founders(trained, tmp_path):
    """GenRL on the world model the test above trained (its connector there) beats random
    and reloads with that world model; the ablation ``genrl_founder_wm`` is placed on
    FOUNDER's world model (its training is the same code path as the baselines above)."""
    agent, data, root = trained
    baseline = _baseline(agent, root, "genrl")
    baseline.learn(data, get_task(TASK).prompt)
    own = root / "run" / "wm-genrl"
    assert (own / "grounding" / f"connector-{agent.vlm_identity}").is_dir()
    assert baseline.wm_run.root == own
    assert final_distance(baseline) < 0.8 * final_distance(None)
    loaded = Founder.load(baseline.save(tmp_path / "genrl"), progress=False)
    assert loaded.parts.wm.config.posterior == "observation"
    ablation = _baseline(agent, root, "genrl_founder_wm")
    assert ablation.wm_run.root == root / "run" / "wm"
    assert ablation.method.shared_stages == ("mapping",)


def test_offline_td3_baseline_trains_from_the_dataset_and_reloads(trained, tmp_path):
    import founder_gym
    from founder_gym.baselines.td3 import PRESETS as TD3_PRESETS
    from founder_gym.baselines.td3 import OfflineTD3

    agent, data, _ = trained
    td3 = OfflineTD3("reach", vlm=agent.vlm, preset="tiny", bc=True, progress=False)
    assert td3.config.bc_alpha == 2.5 and TD3_PRESETS["tiny"].bc_alpha is None
    td3.learn(data, get_task(TASK).prompt, log_dir=tmp_path / "tb")
    assert td3.model._n_updates == TD3_PRESETS["tiny"].steps
    batch = td3.model.replay_buffer.sample(4)
    assert batch.observations.shape == (4, 9, 32, 32)
    assert torch.equal(batch.observations[:, 3:], batch.next_observations[:, :6])  # one frame on
    env_id = get_task(TASK).env_id
    result = founder_gym.evaluate(td3, env_id, n_episodes=2, env_kwargs=ENV)
    assert len(result["returns"]) == 2
    again = founder_gym.evaluate(td3, env_id, n_episodes=2, env_kwargs=ENV)
    assert again["returns"] == result["returns"]  # same seed, same episodes
    loaded = OfflineTD3.load(td3.save(tmp_path / "td3"), env=env_id)
    obs = gym.make(env_id, **ENV).reset(seed=2)[0]
    np.testing.assert_allclose(td3.predict(obs)[0], loaded.predict(obs)[0], rtol=1e-6)
    with pytest.raises(FileNotFoundError, match="not a saved offline TD3"):
        OfflineTD3.load(tmp_path / "nothing")

    from founder_gym.cli.main import main

    _, _, root = trained
    out = tmp_path / "td3-cli"
    args = ["baseline", "td3", "--dataset", str(data), "--task", TASK, "--preset", "tiny"]
    args += ["--steps", "20", "--bc", "--out", str(out), "--model", str(root / "mini.safetensors")]
    assert main(args) == 0
    cli = OfflineTD3.load(out, env=env_id)
    assert cli.meta["steps"] == 20 and cli.meta["prompt"] == get_task(TASK).prompt
    assert cli.config.bc_alpha == 2.5


def test_reward_consistency_of_the_temporal_distance_reward(trained):
    from founder_gym.behavior.learner import temporal_distance_reward
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.eval.reward_eval import MethodReward
    from founder_gym.eval.reward_eval_dataset import evaluate_reward_on_dataset
    from founder_gym.grounding.train import load_distance, load_mapping
    from founder_gym.worldmodel.checkpoint import load_world_model

    agent, data, _ = trained
    run = agent.run / "wm"
    goal = load_mapping(run, agent.vlm_identity).goal(agent.goal_embedding(corner_video()))
    reward = MethodReward(
        "temporal_distance", temporal_distance_reward(load_distance(run)), goal.detach()
    )
    models = {"founder": load_world_model(run)}
    rows = evaluate_reward_on_dataset(models, [reward], OfflineDataset(data), TASK)
    result = rows["temporal_distance"]
    assert result["trajectories"] == 30
    assert result["rank_corr"] > 0.3 and result["spearman"] > 0.3, result
    from founder_gym.cli.main import main

    _, _, root = trained
    argv = ["reward-eval", str(agent.run), "--task", TASK, "--vlm", "mini", "--dataset-episodes"]
    argv += [
        "--model",
        str(root / "mini.safetensors"),
        "--every",
        "3",
        "--methods",
        "temporal_distance",
        "cosine",
    ]
    assert main(argv) == 0
    out = agent.run / "reward_eval" / f"{TASK}-dataset-episodes.json"
    assert set(json.loads(out.read_text())["methods"]) == {"temporal_distance", "cosine"}
    assert "| FOUNDER w/o TempD |" in out.with_suffix(".md").read_text()


def test_report_links_every_stage_and_the_evaluation(trained, tmp_path):
    from founder_gym.cli.main import main

    agent, _, _ = trained
    agent.learn_prompt(corner_video())  # done before: no training
    saved = agent.save(tmp_path / "agent")
    assert json.loads((saved / "agent.json").read_text())["trained_in"]["run"] == str(agent.run)
    from founder_gym.eval.pseudo_reward import plot_real_vs_pseudo, pseudo_reward_fn

    loaded = Founder.load(saved, progress=False)  # finds its run's distance predictor
    result = founder_gym.evaluate(
        loaded,
        get_task(TASK).env_id,
        n_episodes=2,
        env_kwargs=ENV,
        video_dir=saved / "videos",
        trace_fn=pseudo_reward_fn(loaded),
    )
    trace = np.asarray(result["trace"])
    assert trace.shape == np.shape(result["rewards"]) and trace.shape[1] == 2
    assert np.all(trace <= 0) and np.all(trace >= -1)  # -D, D in [0, 1]
    (saved / "eval").mkdir()
    (saved / "eval" / "reach-top-left-v0-seed0.json").write_text(json.dumps(result))
    plot_real_vs_pseudo(result, saved / "eval" / "reach-top-left-v0-seed0.png")
    out = tmp_path / "report.md"
    assert main(["report", str(agent.run), "--agents", str(saved), "--out", str(out)]) == 0
    page = out.read_text()
    for heading in ("## World model", "## Grounding", "## Behaviour", "## Agents"):
        assert heading in page
    assert "### distance" in page and f"### mapping-{agent.vlm_identity}" in page
    assert f"{result['mean_normalized']:.4g}" in page
    assert "real vs pseudo return" in page
    assert (agent.run / "report" / "behavior_curves.png").stat().st_size > 1000
    for target in re.findall(r"!\[[^]]*\]\(([^)]+)\)", page):  # every picture exists
        assert (out.parent / target).is_file(), target
    assert main(["report", str(tmp_path / "nothing")]) == 2


def test_a_per_prompt_agent_warns_once_that_it_ignores_another_prompt(trained):
    agent, _, _ = trained
    agent.learn_prompt(get_task(TASK).prompt)  # done before: no training
    obs = gym.make(get_task(TASK).env_id, **ENV).reset(seed=0, options={"prompt": "go down"})[0]
    with pytest.warns(UserWarning, match="ignores the observation's prompt 'go down'"):
        agent.predict(obs, deterministic=True)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        agent.predict(obs, deterministic=True)  # said once per prompt
        own = dict(obs, prompt=get_task(TASK).prompt)
        agent.predict(own, deterministic=True)  # its own prompt: nothing to say
    assert agent.kind == "per-prompt"


def _on_run(agent, **changes):
    """Another agent on the fixture's pretraining (its VLM, run and config unless changed)."""
    kwargs = {"vlm": agent.vlm, "preset": "tiny", "run_dir": agent.run, "progress": False}
    return Founder("reach", **{**kwargs, "config": agent._config, **changes})


def test_universal_agent_fine_tuning_sampled_goals_and_the_goal_picture(trained, tmp_path):
    from founder_gym.agents.universal import universal_init
    from founder_gym.cli.main import main

    agent, data, root = trained
    universal = _on_run(agent)
    universal.learn(data, total_steps=60)
    init = universal_init(universal.layout, "temporal_distance", 0)
    # a prompt's policy starts from the universal actor and critic
    tuned = _on_run(agent, stage_steps={"behavior": 1})
    tuned.learn_prompt("go to the upper left", from_universal=True)
    first = tuned.parts.learner.state_dict()
    # one Adam step from the universal weights moves each by at most about the learning rate
    moved = max(float((init[k] - first[k]).abs().max()) for k in init if k.startswith("actor."))
    assert 0 < moved <= 1.01 * agent._config.behavior.actor_lr
    assert tuned.parts.behavior_dir.name.endswith("-from-universal-seed0")
    # a seeded stochastic rollout with sampled goals repeats exactly
    env_id = get_task(TASK).env_id
    sampled = _on_run(
        agent,
        config=replace(agent._config, behavior=replace(agent._config.behavior, goal_sample=True)),
        seed=1,  # its own folder: universal/temporal_distance-seed1
    )
    sampled.learn_universal(60)
    runs = [
        founder_gym.evaluate(
            sampled, env_id, n_episodes=2, max_steps=20, env_kwargs=ENV, deterministic=False, seed=4
        )
        for _ in range(2)
    ]
    assert runs[0]["rewards"] != runs[1]["rewards"]  # the generator moved on
    reloaded = Founder.load(sampled.save(tmp_path / "sampled"), vlm=agent.vlm, progress=False)
    assert reloaded.kind == "universal" and reloaded.parts.behavior.goal_sample
    again = founder_gym.evaluate(
        reloaded, env_id, n_episodes=2, max_steps=20, env_kwargs=ENV, deterministic=False, seed=4
    )
    assert again["rewards"] == runs[0]["rewards"]
    # WM-CLIP's goal is no world-model state: no universal policy
    with pytest.raises(ValueError, match="no universal policy"):
        _baseline(agent, root, "wm_clip").learn_universal(10)
    # the goal picture: z_g and the heads decoded, the nearest dataset frames by D
    out = tmp_path / "goal.png"
    vlm = str(root / "mini.safetensors")
    assert (
        main(
            [
                "ground",
                str(agent.run),
                "--prompt",
                "top left",
                "--out",
                str(out),
                "--model",
                vlm,
                "--nearest",
                "4",
            ]
        )
        == 0
    )
    record = json.loads(out.with_suffix(".json").read_text())
    assert len(record["nearest"]) == 4 and record["heads"] == agent._config.mapping.ensemble
    assert sorted(n["distance"] for n in record["nearest"]) == [
        n["distance"] for n in record["nearest"]
    ]
    from PIL import Image

    assert Image.open(out).size[0] >= (1 + record["heads"]) * 32
    # the report shows the goal of each text prompt an agent was evaluated with
    from founder_gym.eval.evaluate import write_evaluation

    saved = tuned.save(tmp_path / "tuned")
    result = founder_gym.evaluate(tuned, env_id, n_episodes=1, max_steps=5, env_kwargs=ENV)
    write_evaluation(saved, result, 0)
    page = tmp_path / "report.md"
    args = ["report", str(agent.run), "--agents", str(saved), "--out", str(page)]
    assert main([*args, "--model", vlm]) == 0
    text = page.read_text()
    assert "## Goals of the evaluated prompts" in text and "no picture" not in text
    assert "'go to the upper left':\n\n![goal](" in text
    for target in re.findall(r"!\[goal\]\(([^)]+)\)", text):
        assert (page.parent / target).is_file(), target
    # a mini VLM from another file is recorded with its file: the agent loads without it
    plain = Founder.load(saved, progress=False)
    assert plain.vlm.identity == agent.vlm_identity
