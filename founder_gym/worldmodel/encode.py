"""Posterior states of every dataset step: ``founder-gym encode RUN --dataset DIR``.

The mapping and distance stages train on these. For each episode the world model observes
the whole episode (in chunks of ``chunk`` steps, carrying the state) and stores::

    RUN/encoded/{dataset name}/{episode}.safetensors
        deter  float32 (N + 1, deter)            h_t
        probs  float16 (N + 1, stoch, classes)   posterior class probabilities of s_t
    RUN/encoded/{dataset name}/manifest.json     weights hash, per-episode fingerprints

The stochastic input of the next step is the posterior's mode, so encoding is deterministic
and independent of batching. An episode is encoded again when its file or the weights change.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from tqdm import tqdm

from founder_gym.common.memory import release_freed_memory
from founder_gym.common.run_layout import WorldModelRun
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.storage import atomic_write_json
from founder_gym.worldmodel.checkpoint import load_world_model, read_run_config, weights_hash
from founder_gym.worldmodel.rssm import State

MANIFEST = "manifest.json"
ENCODE_BATCH = 32


def encoded_dir(run: str | Path, dataset: OfflineDataset) -> Path:
    """Where a run's encodings of ``dataset`` live."""
    return WorldModelRun(Path(run)).encoded(dataset.root)


@torch.no_grad()
def encode_episodes(
    model: torch.nn.Module, dataset: OfflineDataset, indices: list[int], chunk: int = 256
) -> list[dict[str, torch.Tensor]]:
    """Encode episodes of one length together (a batch of ``len(indices)`` sequences).

    Returns per episode ``deter`` ``(N + 1, deter)`` and ``probs`` ``(N + 1, stoch, classes)``.
    The stochastic input of each next step is the posterior's mode, so the result does not
    depend on the batch or the chunking.
    """
    lengths = {int(dataset.lengths[i]) for i in indices}
    if len(lengths) != 1:
        raise ValueError(f"encode_episodes needs episodes of one length, got {sorted(lengths)}")
    parts = [dataset.steps(i) for i in indices]
    images = torch.from_numpy(np.stack([p["image"] for p in parts]))
    actions = torch.from_numpy(np.stack([p["action"] for p in parts]))
    is_first = torch.from_numpy(np.stack([p["is_first"] for p in parts]))
    if images.shape[-2] != model.config.image_size:
        raise ValueError(
            f"{dataset.root}: images are {images.shape[-2]} pixels, the world model's "
            f"{model.config.image_size}"
        )
    state: State | None = None
    deter, probs = [], []
    for start in range(0, images.shape[1], chunk):
        window = slice(start, start + chunk)
        post, _ = model.observe(
            images[:, window], actions[:, window], is_first[:, window], state, sample=False
        )
        state = post.index(slice(None), -1)
        deter.append(post.deter)
        probs.append(post.probs)
    deter_all, probs_all = torch.cat(deter, 1).float(), torch.cat(probs, 1).to(torch.float16)
    return [{"deter": deter_all[k], "probs": probs_all[k]} for k in range(len(indices))]


def encode_episode(
    model: torch.nn.Module, dataset: OfflineDataset, index: int, chunk: int = 256
) -> dict[str, torch.Tensor]:
    """``deter`` ``(N + 1, deter)`` and ``probs`` ``(N + 1, stoch, classes)`` of one episode."""
    return encode_episodes(model, dataset, [index], chunk)[0]


@torch.no_grad()
def encode_dataset(
    run: str | Path,
    dataset: OfflineDataset | str | Path,
    progress: bool = True,
    batch: int = ENCODE_BATCH,
) -> tuple[Path, int]:
    """Encode every episode of ``dataset`` that is missing or outdated, ``batch`` episodes
    of one length at a time. Gradients are off inside; the caller's grad mode comes back on
    return and on errors alike.

    Returns:
        The output directory and the number of episodes encoded by this call.

    Raises:
        CheckpointError: ``run`` has no trained world model.
        DatasetError: the dataset's domain or action size is not the run's.
    """
    data = dataset if isinstance(dataset, OfflineDataset) else OfflineDataset(dataset)
    model = load_world_model(run)
    config = read_run_config(run)
    actions = model.actions if "actions" in config["dataset"] else None
    data.check_compatible(
        config["dataset"]["domain"], model.config.image_size, model.action_dim, actions
    )
    weights = weights_hash(run)
    out = encoded_dir(run, data)
    out.mkdir(parents=True, exist_ok=True)
    manifest_path = out / MANIFEST
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    episodes = manifest.get("episodes", {}) if manifest.get("weights") == weights else {}
    todo = [i for i in range(len(data)) if episodes.get(str(i)) != data.episode_fingerprint(i)]
    bar = tqdm(
        total=int(sum(data.lengths[i] + 1 for i in todo)),
        desc=f"encode {data.root.name}",
        unit="step",
        disable=not progress,
    )
    groups: dict[int, list[int]] = {}
    for i in todo:
        groups.setdefault(int(data.lengths[i]), []).append(i)
    batches = [g[k : k + batch] for g in groups.values() for k in range(0, len(g), batch)]
    for indices in batches:
        for i, tensors in zip(indices, encode_episodes(model, data, indices), strict=True):
            save_file(tensors, str(out / f"{i}.safetensors"))
            episodes[str(i)] = data.episode_fingerprint(i)
            bar.update(int(data.lengths[i]) + 1)
        atomic_write_json(
            manifest_path,
            {"weights": weights, "dataset": str(data.root.resolve()), "episodes": episodes},
        )
        release_freed_memory()
    bar.close()
    return out, len(todo)


def load_encoded(
    run: str | Path, dataset: OfflineDataset | str | Path
) -> list[dict[str, torch.Tensor]]:
    """The stored states of every episode: ``deter`` float32 ``(N + 1, deter)`` and ``probs``
    float32 ``(N + 1, stoch, classes)``.

    Raises:
        FileNotFoundError: nothing encoded, or encodings outdated (dataset or weights changed).
    """
    data = dataset if isinstance(dataset, OfflineDataset) else OfflineDataset(dataset)
    out = encoded_dir(run, data)
    manifest_path = out / MANIFEST
    hint = f"run `founder-gym encode {run} --dataset {data.root}`"
    if not manifest_path.exists():
        raise FileNotFoundError(f"{data.root} is not encoded by {run}; {hint}")
    manifest = json.loads(manifest_path.read_text())
    if manifest.get("weights") != weights_hash(run):
        raise FileNotFoundError(f"encodings in {out} are from other weights; {hint}")
    stale = [
        i
        for i in range(len(data))
        if manifest["episodes"].get(str(i)) != data.episode_fingerprint(i)
    ]
    if stale:
        raise FileNotFoundError(
            f"encodings in {out} are out of date for {len(stale)} episodes (first: {stale[0]}); {hint}"
        )
    result = []
    for i in range(len(data)):
        tensors = load_file(str(out / f"{i}.safetensors"))
        result.append({"deter": tensors["deter"], "probs": tensors["probs"].float()})
    return result
