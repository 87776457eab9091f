"""Encoding datasets into world-model states, and the world-model CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from founder_gym.cli.main import main
from founder_gym.data.dataset import OfflineDataset
from founder_gym.worldmodel import preset
from founder_gym.worldmodel.encode import encode_dataset, encode_episode, load_encoded
from founder_gym.worldmodel.trainer import train_world_model
from tests.toy_data import write_square_dataset

SIZE = 32


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("enc")
    data = write_square_dataset(root / "square-v0", episodes=4, length=20, size=SIZE)
    p = preset("tiny", image_size=SIZE, steps=3)
    train_world_model(data, root / "run", p.model, p.train, progress=False, evaluate_at_end=False)
    return root / "run", data


def test_encode_stores_every_step_and_is_reused(trained, tmp_path):
    run, data = trained
    out, done = encode_dataset(run, data, progress=False)
    assert done == 4
    states = load_encoded(run, data)
    c = preset("tiny").model
    assert len(states) == 4
    assert states[0]["deter"].shape == (21, c.deter)
    assert states[0]["probs"].shape == (21, c.stoch, c.classes)
    torch.testing.assert_close(
        states[0]["probs"].sum(-1), torch.ones(21, c.stoch), atol=2e-3, rtol=0
    )
    assert encode_dataset(run, data, progress=False)[1] == 0  # cached
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["episodes"]) == {"0", "1", "2", "3"}


def test_encoding_is_reproducible_and_chunking_does_not_matter(trained):
    run, data = trained
    from founder_gym.worldmodel.checkpoint import load_world_model

    model = load_world_model(run)
    dataset = OfflineDataset(data)
    whole = encode_episode(model, dataset, 1, chunk=256)
    pieces = encode_episode(model, dataset, 1, chunk=7)
    torch.testing.assert_close(whole["deter"], pieces["deter"])
    torch.testing.assert_close(whole["probs"], pieces["probs"])
    from founder_gym.worldmodel.encode import encode_episodes

    together = encode_episodes(model, dataset, [0, 1, 2, 3])
    torch.testing.assert_close(together[1]["deter"], whole["deter"], atol=1e-5, rtol=1e-5)
    with pytest.raises(ValueError, match="one length"):
        encode_episodes(model, _uneven(dataset.root.parent), [0, 1])


def _uneven(root):
    from founder_gym.data.storage import DatasetWriter
    from tests.toy_data import ACTION_SPACE, square_episode

    rng = np.random.default_rng(0)
    writer = DatasetWriter.open(root / "uneven-v0", "reach", SIZE, ACTION_SPACE)
    writer.write(square_episode(5, rng, SIZE))
    writer.write(square_episode(6, rng, SIZE))
    return OfflineDataset(root / "uneven-v0")


@pytest.fixture
def grad_restored():
    """Turn gradients back on after the test, whatever the code under test left."""
    yield
    torch.set_grad_enabled(True)


@pytest.mark.parametrize("grad_before", [True, False])
def test_encode_restores_the_grad_mode_on_errors_and_on_return(
    trained, tmp_path, monkeypatch, grad_before, grad_restored
):
    run, _ = trained
    # a dataset (and encoding directory) of its own, so nothing is cached and every episode
    # goes to encode_episodes
    name = f"fresh-grad-{'on' if grad_before else 'off'}-v0"
    data = write_square_dataset(tmp_path / name, episodes=2, length=6, size=SIZE)
    seen = []

    def broken(*args, **kwargs):
        seen.append(torch.is_grad_enabled())
        raise RuntimeError("encoding failed")

    import founder_gym.worldmodel.encode as encode_module

    with monkeypatch.context() as patch:
        patch.setattr(encode_module, "encode_episodes", broken)
        torch.set_grad_enabled(grad_before)
        with pytest.raises(RuntimeError, match="encoding failed"):
            encode_dataset(run, data, progress=False)
        assert seen == [False]  # encoding ran without gradients
        assert torch.is_grad_enabled() is grad_before
    torch.set_grad_enabled(grad_before)
    assert encode_dataset(run, data, progress=False)[1] == 2
    assert torch.is_grad_enabled() is grad_before


def test_encode_refuses_another_domain_and_missing_runs(trained, tmp_path):
    run, _ = trained
    import numpy as np

    from founder_gym.data.storage import DatasetError, DatasetWriter
    from tests.toy_data import ACTION_SPACE, square_episode

    writer = DatasetWriter.open(tmp_path / "kitchen-v0", "kitchen", SIZE, ACTION_SPACE)
    writer.write(square_episode(5, np.random.default_rng(0), SIZE))
    with pytest.raises(DatasetError, match="'kitchen'"):
        encode_dataset(run, tmp_path / "kitchen-v0", progress=False)
    with pytest.raises(FileNotFoundError, match="not encoded"):
        load_encoded(run, tmp_path / "kitchen-v0")
    with pytest.raises(FileNotFoundError, match="not a world-model run"):
        encode_dataset(tmp_path / "missing", tmp_path / "kitchen-v0", progress=False)


def test_cli_pretrain_resume_and_encode(tmp_path, capsys):
    data = write_square_dataset(tmp_path / "square-v0", episodes=3, length=20, size=SIZE)
    run = tmp_path / "run"
    base = ["pretrain", "wm", "--dataset", str(data), "--out", str(run), "--preset", "tiny"]
    assert main([*base, "--steps", "2", "--checkpoint-every", "1"]) == 0
    assert "held-out MSE per pixel" in capsys.readouterr().out
    assert main([*base, "--steps", "3"]) == 2
    assert "--resume" in capsys.readouterr().out
    assert main([*base, "--steps", "3", "--resume"]) == 0
    assert "step 3 (1 steps" in capsys.readouterr().out
    assert main(["encode", str(run), "--dataset", str(data)]) == 0
    assert "encoded 3 episodes" in capsys.readouterr().out
    assert (
        main(
            [
                "pretrain",
                "wm",
                "--dataset",
                str(data),
                "--out",
                str(tmp_path / "x"),
                "--preset",
                "big",
            ]
        )
        == 2
    )
    assert "unknown world-model preset 'big'" in capsys.readouterr().out
