"""A prompt's goal shown as a picture: what the grounded goal state looks like.

``ground_picture(run, prompt, out)`` writes one PNG of two rows:

1. ``z_g``, the mean of ``Q(z | e_g)`` (the goal the policy acts toward), decoded by the
   world model's decoder, then each ensemble head's goal (``h``'s mean with that head's
   classes), decoded: where the heads disagree the goal is uncertain;
2. the dataset frames whose encoded states are nearest to ``z_g`` by the temporal distance
   ``D(z, z_g)``, each labelled with its distance.

A JSON file beside it holds the distances and where each frame comes from.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from founder_gym.worldmodel.rssm import State

BATCH = 4096  # encoded rows scored by D at once
PICTURE_SIZE = 128  # frames are upscaled to about this many pixels a side


def _decode(wm: Any, feat: torch.Tensor) -> np.ndarray:
    """uint8 ``(N, S, S, 3)`` images of ``(N, F)`` features."""
    deter = wm.config.deter
    state = State(feat[:, :deter], feat[:, deter:], torch.zeros(len(feat), 1))
    with torch.no_grad():
        images = wm.decode(state)
    return ((images + 0.5).clamp(0, 1) * 255).round().to(torch.uint8).numpy()


def nearest_rows(
    states: Any, distance: torch.nn.Module, goal: torch.Tensor, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` encoded rows with the smallest ``D(z_row, z_g)``: (rows, distances).

    A row's state is ``h`` with the mode (one-hot argmax) of its classes: ``D`` was trained
    on one-hot states, and the mode makes the ranking deterministic.

    Args:
        states: :class:`~founder_gym.grounding.states.EncodedStates`.
        distance: ``D``.
        goal: ``(1, F)`` goal features.
        k: how many.
    """
    scores = []
    with torch.no_grad():
        for begin in range(0, len(states), BATCH):
            rows = torch.arange(begin, min(begin + BATCH, len(states)))
            probs = states.probs[rows].float()
            mode = torch.nn.functional.one_hot(probs.argmax(-1), probs.shape[-1]).float()
            feat = torch.cat([states.deter[rows], mode.flatten(1)], -1)
            scores.append(distance(feat, goal.expand(len(rows), -1)))
    flat = torch.cat(scores)
    order = torch.argsort(flat)[:k]
    return order.numpy(), flat[order].numpy()


def ground_picture(
    run: str | Path,
    prompt: str | np.ndarray,
    out: str | Path,
    vlm: Any = "mini",
    nearest: int = 6,
) -> dict[str, Any]:
    """Write the goal picture of ``prompt`` in FOUNDER run ``run`` to ``out`` (PNG) and its
    record to ``out`` with ``.json``; returns the record.

    Args:
        run: a pretrained FOUNDER run directory (world model, aligner, mapping, distance).
        prompt: text or a uint8 ``(8, H, W, 3)`` video.
        out: the PNG to write.
        vlm: the run's VLM (name or object; its identity must be the run's).
        nearest: dataset frames to show.

    Raises:
        FileNotFoundError: ``run`` is not a FOUNDER run, or a stage it needs is missing.
        ValueError: another VLM than the run's.
    """
    from founder_gym.agents.founder import Founder
    from founder_gym.common.media import label_frame
    from founder_gym.common.run_layout import RunLayout
    from founder_gym.grounding.train import load_distance, load_mapping, load_states
    from founder_gym.worldmodel.checkpoint import load_world_model

    layout = RunLayout(Path(run))
    if not layout.meta.is_file():
        raise FileNotFoundError(f"{run} is not a FOUNDER run directory (no founder.json)")
    meta = json.loads(layout.meta.read_text())
    agent = Founder(
        meta["domain"], vlm=vlm, preset=meta["preset"], run_dir=layout.root, progress=False
    )
    if agent.vlm.identity != meta["vlm"]:
        raise ValueError(
            f"{run} was grounded in VLM {meta['vlm']!r}, the given VLM is {agent.vlm.identity!r}"
        )
    wm = load_world_model(layout.wm.root)
    mapping = load_mapping(layout.wm.root, meta["vlm"])
    distance = load_distance(layout.wm.root)
    embed = agent.goal_embedding(prompt)
    with torch.no_grad():
        mean, _, logp = mapping(embed)
        goal = mapping.goal(embed)
        heads = torch.cat(
            [torch.cat([mean, logp[:, k].exp().flatten(1)], -1) for k in range(logp.shape[1])]
        )
    states, dataset, _ = load_states(layout.wm.root)
    rows, dists = nearest_rows(states, distance, goal, nearest)
    frames, sources = [], []
    for row, dist in zip(rows, dists, strict=True):
        episode, step = int(states.episode[row]), int(states.step[row])
        frames.append((dataset.images(episode)[step], f"D={dist:.2f}"))
        sources.append(
            {"episode": episode, "step": step, "distance": float(dist), **_source(dataset, episode)}
        )
    decoded = [(_decode(wm, goal)[0], "z_g")]
    decoded += [(img, f"head {k}") for k, img in enumerate(_decode(wm, heads))]
    picture = _rows([decoded, frames], max(1, PICTURE_SIZE // wm.config.image_size), label_frame)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    from PIL import Image

    Image.fromarray(picture).save(out)
    record = {
        "prompt": prompt if isinstance(prompt, str) else "<video>",
        "run": str(layout.root),
        "picture": str(out),
        "heads": int(logp.shape[1]),
        "nearest": sources,
    }
    out.with_suffix(".json").write_text(json.dumps(record, indent=2))
    return record


def _source(dataset: Any, episode: int) -> dict[str, Any]:
    """What recorded ``episode`` (policy and task), where the dataset says."""
    try:
        source = dataset.source(episode)
    except Exception:  # an older dataset without sources
        return {}
    return {k: source[k] for k in ("policy", "task") if k in source}


def _rows(rows: list[list[tuple[np.ndarray, str]]], scale: int, label: Any) -> np.ndarray:
    """uint8 picture of rows of labelled equal-size frames (upscaled by ``scale``)."""
    size = rows[0][0][0].shape[0] * scale
    width = max(len(r) for r in rows) * size
    canvas = np.zeros((len(rows) * size, width, 3), np.uint8)
    for i, row in enumerate(rows):
        for j, (frame, text) in enumerate(row):
            big = np.ascontiguousarray(frame.repeat(scale, 0).repeat(scale, 1))
            canvas[i * size : (i + 1) * size, j * size : (j + 1) * size] = label(big, text)
    return canvas
