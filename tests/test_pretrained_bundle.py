"""Pretraining bundles: a run's shared pretraining exported, installed for another dataset
of the same kind, and used by a new agent without training it again."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from founder_gym.agents.founder import Founder
from founder_gym.agents.pretrained import (
    BUNDLE_FILE,
    export_pretraining,
    install_pretraining,
    read_bundle,
)
from founder_gym.common.errors import CheckpointError
from founder_gym.common.training_state import load_training_state
from founder_gym.data.collect import collect
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.recipes import Part
from founder_gym.data.storage import DatasetError
from founder_gym.tasks import get_task
from founder_gym.vlm import load_vlm
from founder_gym.vlm.mini import MiniConfig
from founder_gym.vlm.train_mini import MiniTrainConfig, train_mini

ENV = {"image_size": 32}
STEPS = {"wm": 30, "mapping": 30, "distance": 30, "aligner": 30, "behavior": 4}


def _collect(root, steps, seed, size=32):
    env = {**ENV, "image_size": size}
    collect(
        "reach",
        [Part("random", "reach-center", steps)],
        root,
        seed=seed,
        image_size=size,
        progress=False,
        env_kwargs=env,
    )
    return OfflineDataset(root)


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    root = tmp_path_factory.mktemp("bundle")
    data = _collect(root / "reach-a-v0", 800, seed=0)
    weights = train_mini(
        [data],
        root / "mini.safetensors",
        MiniConfig(dim=32, image_size=32, channels=(8, 16, 16)),
        MiniTrainConfig(steps=30, batch_size=16),
        progress=False,
    )
    vlm = load_vlm("mini", weights=weights)
    agent = Founder(
        "reach", vlm=vlm, preset="tiny", run_dir=root / "run", progress=False, stage_steps=STEPS
    )
    agent.pretrain(data)
    bundle = export_pretraining(agent.run, root / "bundle", note="test").parent
    return agent, vlm, bundle, root


def test_an_installed_bundle_is_used_as_trained(source, tmp_path):
    agent, vlm, bundle, _ = source
    manifest = read_bundle(bundle)
    assert manifest["domain"] == "reach" and manifest["vlm"] == vlm.identity
    assert {k: v["steps"] for k, v in manifest["stages"].items()} == {
        "wm": 30,
        "mapping": 30,
        "distance": 30,
    }
    assert manifest["source_dataset"]["root"] == "reach-a-v0"  # no local path is shipped
    other = _collect(tmp_path / "reach-b-v0", 300, seed=1)
    new = Founder(
        "reach",
        vlm=vlm,
        preset="tiny",
        run_dir=tmp_path / "run",
        progress=False,
        stage_steps={"behavior": 4},
    )
    new.pretrain(other, bundle)
    assert new.stage_steps["wm"] == 30
    for stage in ("wm", "wm/grounding/distance", f"wm/grounding/mapping-{vlm.identity}"):
        before = load_file(str(agent.run / stage / "checkpoint" / "model.safetensors"))
        after = load_file(str(new.run / stage / "checkpoint" / "model.safetensors"))
        assert before.keys() == after.keys()
        for key, value in before.items():
            assert after[key].dtype == value.dtype  # stored in float16, installed as float32
            torch.testing.assert_close(after[key], value, rtol=1e-3, atol=1e-3)
        state = json.loads((new.run / stage / "checkpoint" / "state.json").read_text())
        assert state["step"] == 30 and state["installed_from"] == str(bundle.resolve())
    config = json.loads((new.run / "wm" / "config.json").read_text())
    assert config["dataset"]["total_steps"] == other.total_steps  # the new dataset's record
    assert (new.run / "wm" / "encoded" / "reach-b-v0").is_dir()
    assert new.layout.aligner(vlm.identity).is_file()
    for health in ("wm/eval.json", "wm/grounding/distance/diagnostic.json"):
        assert (new.run / health).read_text() == (agent.run / health).read_text()
    wm_before = (new.run / "wm" / "checkpoint" / "state.json").read_text()
    new.learn_prompt(get_task("reach-top-left").prompt)
    obs, _ = _reset(new)
    action, _ = new.predict(obs)
    assert np.all(np.abs(action) <= 1)
    again = Founder("reach", vlm=vlm, preset="tiny", run_dir=tmp_path / "run", progress=False)
    again.pretrain(other, bundle)  # installed stages are kept, nothing trains again
    assert (new.run / "wm" / "checkpoint" / "state.json").read_text() == wm_before


def _reset(agent):
    import gymnasium as gym

    env = gym.make(get_task("reach-top-left").env_id, **ENV)
    return env.reset(seed=0)


def test_a_bundle_refuses_other_data_vlms_presets_and_more_steps(source, tmp_path):
    _, vlm, bundle, root = source
    data = OfflineDataset(root / "reach-a-v0")
    small = _collect(tmp_path / "reach-24-v0", 120, seed=2, size=24)
    with pytest.raises(DatasetError, match=r"image_size=32.*has 24"):
        install_pretraining(bundle, tmp_path / "r1", small, vlm.identity, "tiny")
    with pytest.raises(ValueError, match=r"pretrained with vlm 'mini-.*'mini-0000'"):
        install_pretraining(bundle, tmp_path / "r2", data, "mini-0000", "tiny")
    with pytest.raises(ValueError, match=r"preset 'tiny'.*'small'"):
        install_pretraining(bundle, tmp_path / "r3", data, vlm.identity, "small")
    with pytest.raises(ValueError, match=r"'wm' was trained 30 steps.*asked 31"):
        install_pretraining(bundle, tmp_path / "r4", data, vlm.identity, "tiny", {"wm": 31})
    for path in ("r1", "r2", "r3", "r4"):
        assert not (tmp_path / path / "wm").exists()  # a refused install writes no stage
    with pytest.raises(CheckpointError, match="not a pretraining bundle"):
        read_bundle(tmp_path)
    install_pretraining(bundle, tmp_path / "ok", data, vlm.identity, "tiny")
    model = torch.nn.Linear(1, 1)
    with pytest.raises(CheckpointError, match=r"no optimiser state .*installed from the bundle"):
        load_training_state(tmp_path / "ok" / "wm", model, torch.optim.Adam(model.parameters()))
    broken = tmp_path / "broken"
    broken.mkdir()
    manifest = json.loads((bundle / BUNDLE_FILE).read_text())
    (broken / BUNDLE_FILE).write_text(json.dumps({**manifest, "format": 99}))
    with pytest.raises(CheckpointError, match="format 99"):
        read_bundle(broken)


def test_a_bundle_is_regrounded_in_another_vlm(source, tmp_path):
    agent, vlm, bundle, root = source
    data = OfflineDataset(root / "reach-a-v0")
    weights = train_mini(  # another VLM: other weights, so another identity
        [data],
        tmp_path / "mini-b.safetensors",
        MiniConfig(dim=32, image_size=32, channels=(8, 16, 16)),
        MiniTrainConfig(steps=10, batch_size=16, seed=1),
        progress=False,
    )
    other_vlm = load_vlm("mini", weights=weights)
    assert other_vlm.identity != vlm.identity
    new = Founder(
        "reach",
        vlm=other_vlm,
        preset="tiny",
        run_dir=tmp_path / "run",
        progress=False,
        stage_steps={"mapping": 12, "aligner": 10},
    )
    with pytest.raises(ValueError, match="pretrained with vlm"):
        new.pretrain(data, bundle)  # without reground another VLM is refused
    assert not (tmp_path / "run" / "wm").exists()
    new.pretrain(data, bundle, reground=True)
    for stage in ("wm", "wm/grounding/distance"):  # installed as trained
        before = load_file(str(agent.run / stage / "checkpoint" / "model.safetensors"))
        after = load_file(str(new.run / stage / "checkpoint" / "model.safetensors"))
        for key, value in before.items():
            torch.testing.assert_close(after[key], value, rtol=1e-3, atol=1e-3)
        state = json.loads((new.run / stage / "checkpoint" / "state.json").read_text())
        assert state["installed_from"] == str(bundle.resolve())
    mapping = new.run / "wm" / "grounding" / f"mapping-{other_vlm.identity}"
    state = json.loads((mapping / "checkpoint" / "state.json").read_text())
    assert state["step"] == 12 and "installed_from" not in state  # trained here, its budget
    assert not (new.run / "wm" / "grounding" / f"mapping-{vlm.identity}").exists()
    assert new.layout.aligner(other_vlm.identity).is_file()
    assert not new.layout.aligner(vlm.identity).exists()
    manifest = read_bundle(export_pretraining(new.run, tmp_path / "bundle-b").parent)
    assert manifest["vlm"] == other_vlm.identity
    assert manifest["stages"]["mapping"]["steps"] == 12
