"""Cached clip embeddings of a dataset: clip windows, reuse, invalidation."""

import numpy as np
import pytest
import torch

from founder_gym.data.collect import collect
from founder_gym.data.recipes import Part
from founder_gym.vlm import load_vlm
from founder_gym.vlm.embed import clip_indices, embed_dataset, load_embeddings
from founder_gym.vlm.tiny_models import save_tiny_clip


def test_clip_indices_pad_with_the_first_frame():
    idx = clip_indices(10, 8)
    assert idx.shape == (10, 8)
    assert idx[0].tolist() == [0] * 8
    assert idx[3].tolist() == [0, 0, 0, 0, 0, 1, 2, 3]
    assert idx[9].tolist() == list(range(2, 10))


def test_embed_once_reuse_and_invalidate(tmp_path):
    root = tmp_path / "reach-v0"
    collect("reach", [Part("random", "reach-center", 200)], root, progress=False)
    vlm = load_vlm(
        "clip",
        model_id_or_path=str(save_tiny_clip(tmp_path / "clip")),
        local_files_only=True,
        batch_size=32,
    )
    out, done = embed_dataset(root, vlm, progress=False)
    assert done == 2 and (out / "manifest.json").exists()
    embeddings = load_embeddings(root, vlm.identity)
    assert [e.shape for e in embeddings] == [(101, vlm.dim), (101, vlm.dim)]
    from founder_gym.data.dataset import OfflineDataset

    first = np.asarray(OfflineDataset(root).images(0)[:1]).repeat(8, axis=0)[None]
    torch.testing.assert_close(embeddings[0][0], vlm.embed_video(first)[0], atol=2e-3, rtol=1e-2)
    assert embed_dataset(root, vlm, progress=False)[1] == 0  # reused
    collect(
        "reach", [Part("random", "reach-center", 300)], root, progress=False
    )  # one more episode
    with pytest.raises(FileNotFoundError, match="out of date"):
        load_embeddings(root, vlm.identity)
    assert embed_dataset(root, vlm, progress=False)[1] == 1
    assert len(load_embeddings(root, vlm.identity)) == 3
    with pytest.raises(FileNotFoundError, match="founder-gym embed"):
        load_embeddings(root, "mini-other")


def _embed_in_a_process(root, model, queue):
    vlm = load_vlm("clip", model_id_or_path=model, local_files_only=True, batch_size=32)
    queue.put(embed_dataset(root, vlm, progress=False)[1])


def test_two_processes_embedding_one_dataset_take_turns(tmp_path):
    import multiprocessing as mp

    root = tmp_path / "reach-v0"
    collect("reach", [Part("random", "reach-center", 600)], root, progress=False)
    model = str(save_tiny_clip(tmp_path / "clip"))
    context = mp.get_context("spawn")
    queue = context.Queue()
    procs = [
        context.Process(target=_embed_in_a_process, args=(root, model, queue)) for _ in range(2)
    ]
    for proc in procs:
        proc.start()
    for proc in procs:
        proc.join(timeout=120)
    assert [proc.exitcode for proc in procs] == [0, 0]
    assert sorted(queue.get(timeout=5) for _ in procs) == [0, 6]  # the later one reuses all
    vlm = load_vlm("clip", model_id_or_path=model, local_files_only=True)
    assert len(load_embeddings(root, vlm.identity)) == 6


def test_cli_embed_and_align(tmp_path, capsys):
    from founder_gym.cli.main import main

    root = tmp_path / "reach-v0"
    collect("reach", [Part("random", "reach-center", 200)], root, progress=False)
    model = str(save_tiny_clip(tmp_path / "clip"))
    assert main(["embed", str(root), "--vlm", "clip", "--model", model, "--offline"]) == 0
    assert "embedded 2 episodes" in capsys.readouterr().out
    out = tmp_path / "aligner.safetensors"
    args = [
        "vlm",
        "align",
        str(root),
        "--vlm",
        "clip",
        "--model",
        model,
        "--offline",
        "--out",
        str(out),
        "--steps",
        "20",
    ]
    assert main(args) == 0 and out.exists()
    assert (
        main(["embed", str(root), "--vlm", "mini", "--model", str(tmp_path / "none.safetensors")])
        == 2
    )
    assert "vlm train" in capsys.readouterr().out
