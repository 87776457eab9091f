"""Data-parallel training with torch.distributed: two gloo ranks launched by torchrun on the
tiny preset against one process with the same global batch."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from founder_gym.cli.main import main
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.sampler import SequenceSampler
from founder_gym.worldmodel import preset
from founder_gym.worldmodel.encode import encode_dataset
from founder_gym.worldmodel.trainer import train_world_model
from tests.toy_data import write_square_dataset

SIZE = 32
# Same global batch, same batches, same initial weights: the ranks' averaged gradient is the
# single process's up to float summation order, so the distance predictor (no sampling in
# its step) matches to float precision.
DETERMINISTIC_ATOL = 1e-5
# The world model samples its latent states from the torch stream, which two ranks draw
# differently from one process: its loss after a few steps agrees within this fraction.
WM_LOSS_RTOL = 0.05


def _torchrun(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "FOUNDER_GYM_PRECISION": "fp32"}
    env.pop("WORLD_SIZE", None)
    command = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc-per-node",
        "2",
        "-m",
        "founder_gym.cli.main",
        *args,
    ]
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    root = tmp_path_factory.mktemp("ddp")
    data = OfflineDataset(
        write_square_dataset(root / "square-v0", episodes=6, length=64, size=SIZE)
    )
    p = preset("tiny", image_size=SIZE, steps=3)
    torch.manual_seed(0)
    train_world_model(data, root / "run", p.model, p.train, progress=False, evaluate_at_end=False)
    encode_dataset(root / "run", data, progress=False)
    return root, data


def test_rank_shards_together_are_the_single_process_batch(toy):
    _, data = toy
    whole = SequenceSampler(data, 8, 6, seed=3).sample()
    parts = [SequenceSampler(data, 8, 6, seed=3, shard=slice(r * 4, r * 4 + 4)) for r in (0, 1)]
    shards = [p.sample() for p in parts]
    for key in ("image", "action", "episode", "start"):
        torch.testing.assert_close(torch.cat([s[key] for s in shards]), whole[key])


def test_two_ranks_train_the_distance_predictor_as_one_process(toy, tmp_path, capsys):
    root, _ = toy
    single, ranks = tmp_path / "single", tmp_path / "ranks"
    shutil.copytree(root / "run", single)
    shutil.copytree(root / "run", ranks)
    args = ["pretrain", "distance", "--preset", "tiny", "--steps", "6"]
    assert main([*args[:2], str(single), *args[2:]]) == 0
    done = _torchrun([*args[:2], str(ranks), *args[2:]], tmp_path)
    assert "world size 2, global batch 64" in done.stdout
    assert "world size 1, global batch 64" in capsys.readouterr().out
    weights = "grounding/distance/checkpoint/model.safetensors"
    one, two = load_file(single / weights), load_file(ranks / weights)
    assert one.keys() == two.keys()
    for key in one:
        torch.testing.assert_close(two[key], one[key], atol=DETERMINISTIC_ATOL, rtol=0)
    # rank 0 alone logged: one metrics line per log step, the same steps as one process
    lines = (ranks / "grounding/distance/metrics.jsonl").read_text().splitlines()
    assert [json.loads(x)["step"] for x in lines] == [
        json.loads(x)["step"]
        for x in (single / "grounding/distance/metrics.jsonl").read_text().splitlines()
    ]


def test_two_ranks_train_the_world_model_and_resume(toy, tmp_path):
    _, data = toy
    args = ["--dataset", str(data.root), "--preset", "tiny", "--batch-size", "8"]
    assert main(["pretrain", "wm", *args, "--out", str(tmp_path / "one"), "--steps", "4"]) == 0
    done = _torchrun(
        ["pretrain", "wm", *args, "--out", str(tmp_path / "two"), "--steps", "4"], tmp_path
    )
    assert "world size 2, global batch 8x8" in done.stdout

    def last_total(run: Path) -> float:
        return json.loads((run / "metrics.jsonl").read_text().splitlines()[-1])["total"]

    one, two = last_total(tmp_path / "one"), last_total(tmp_path / "two")
    assert two == pytest.approx(one, rel=WM_LOSS_RTOL)
    # resume with the same number of ranks continues from rank 0's checkpoint
    _torchrun(
        ["pretrain", "wm", *args, "--out", str(tmp_path / "two"), "--steps", "6", "--resume"],
        tmp_path,
    )
    state = json.loads((tmp_path / "two" / "checkpoint" / "state.json").read_text())
    assert state["step"] == 6
    assert np.isfinite(last_total(tmp_path / "two"))


def test_commands_that_do_not_train_refuse_torchrun(monkeypatch, capsys):
    monkeypatch.setenv("WORLD_SIZE", "2")
    assert main(["tasks"]) == 2
    assert "does not train data-parallel" in capsys.readouterr().out
