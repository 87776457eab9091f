"""Cross-domain video prompt sets (the paper's "Cross-domain Video Task Solving").

- ``cross-embodiment``: a behaviour (run, flip) performed by one body (cheetah, walker,
  stickman) is the prompt for the same behaviour of the other bodies;
- ``cross-view``: a task performed by its own body, filmed from another camera (DMC camera
  1; the kitchen's right and top views).

Each video is rendered by a domain's saved expert (:mod:`founder_gym.eval.prompt_videos`)
and stored as ``{name}.npy`` (uint8 ``(8, S, S, 3)``) with a GIF; ``manifest.json`` lists,
for each video, what it shows and the target tasks it is a prompt for. A video whose expert
was not collected is listed under ``missing`` with the reason, never replaced.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from founder_gym.tasks import TASKS, get_task

EMBODIMENTS = ("cheetah", "walker", "stickman")
BEHAVIOURS = ("run", "flip")
CROSS_VIEWS: dict[str, tuple[int | str, ...]] = {
    "cheetah": (1,),
    "walker": (1,),
    "stickman": (1,),
    "quadruped": (1,),
    "kitchen": ("right", "top"),
}
KINDS = ("cross-embodiment", "cross-view")


@dataclass(frozen=True)
class PromptSpec:
    """One prompt video: who performs which task from which camera, and what it prompts."""

    name: str
    source_task: str
    camera: int | str | None
    target_tasks: tuple[str, ...]


def prompt_specs(kind: str) -> list[PromptSpec]:
    """The videos of a prompt set.

    Raises:
        ValueError: unknown kind.
    """
    if kind == "cross-embodiment":
        specs = []
        for behaviour in BEHAVIOURS:
            for source in EMBODIMENTS:
                targets = tuple(
                    f"{d}-{behaviour}"
                    for d in EMBODIMENTS
                    if d != source and f"{d}-{behaviour}" in TASKS
                )
                specs.append(
                    PromptSpec(f"{source}-{behaviour}", f"{source}-{behaviour}", None, targets)
                )
        return specs
    if kind == "cross-view":
        specs = []
        for name, task in TASKS.items():
            for camera in CROSS_VIEWS.get(task.domain, ()):
                specs.append(PromptSpec(f"{name}-cam{camera}", name, camera, (name,)))
        return specs
    raise ValueError(f"unknown prompt set {kind!r}; choose one of {KINDS}")


def make_prompt_set(
    kind: str, datasets: str | Path, out: str | Path, pattern: str = "cpu-small-{domain}-v0"
) -> dict:
    """Render the prompt set ``kind`` from the experts of the datasets under ``datasets``
    (``pattern`` names each domain's dataset folder); returns the manifest."""
    from founder_gym.common.media import write_gif
    from founder_gym.eval.prompt_videos import has_expert, render_prompt_video

    out = Path(out) / kind
    out.mkdir(parents=True, exist_ok=True)
    made, missing = [], []
    for spec in prompt_specs(kind):
        dataset = Path(datasets) / pattern.format(domain=get_task(spec.source_task).domain)
        if not has_expert(dataset, spec.source_task):
            why = f"no expert of {spec.source_task} in {dataset} nor shipped"
            missing.append({**asdict(spec), "why": why})
            continue
        video = render_prompt_video(dataset, spec.source_task, spec.camera)
        np.save(out / f"{spec.name}.npy", video)
        write_gif(out / f"{spec.name}.gif", video.repeat(2, 1).repeat(2, 2), fps=8)
        made.append({**asdict(spec), "file": f"{spec.name}.npy", "shape": list(video.shape)})
    manifest = {"kind": kind, "videos": made, "missing": missing}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return manifest
