"""``founder-gym doctor RUN``: the health of every stage of an existing run, from its files.

Each stage's held-out diagnostic (``wm/eval.json``, ``aligner-{vlm}.diagnostic.json``, the
grounding modules' ``diagnostic.json``, each policy's ``metrics.jsonl``) is judged against
its reference by :mod:`founder_gym.common.health`; a stage that is missing gets a row saying
it is not trained. ``RUN`` is a FOUNDER run (``founder.json``) or a world-model run
(``pretrain wm --out``: its ``config.json`` and ``checkpoint/``).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from founder_gym.common.health import (
    METRICS,
    StageHealth,
    aligner_health,
    behaviour_health,
    distance_health,
    mapping_health,
    not_checked,
    read_metric,
    world_model_health,
)
from founder_gym.common.run_layout import RunLayout, WorldModelRun
from founder_gym.common.training_loop import METRICS_FILE
from founder_gym.common.training_state import CHECKPOINT_DIR, CONFIG_FILE

DIAGNOSTIC_FILE = "diagnostic.json"
ALIGNER_PREFIX, ALIGNER_SUFFIX = "aligner-", ".safetensors"


def _read_json(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _is_world_model_run(root: Path) -> bool:
    return (root / CONFIG_FILE).is_file() and (
        (root / CHECKPOINT_DIR).is_dir() or WorldModelRun(root).quality.is_file()
    )


def world_model_rows(wm: WorldModelRun) -> list[StageHealth]:
    """The world model's row and one per grounding module of a world-model run
    (mapping per VLM, distance, distance over stochastic states)."""
    quality = _read_json(wm.quality)
    if quality is not None:
        rows = [world_model_health(quality)]
    elif (wm.root / CONFIG_FILE).is_file():
        reason = f"no {wm.quality.name} (training unfinished or evaluate_at_end off)"
        rows = [not_checked("world model", METRICS["world model"], reason)]
    else:
        rows = [not_checked("world model", METRICS["world model"], "not trained")]
    mappings = sorted(wm.grounding.glob("mapping-*"))
    rows += [
        _grounding_row(p, mapping_health, "mapping", f"mapping {p.name.removeprefix('mapping-')}")
        for p in mappings
    ]
    if not mappings:
        rows.append(not_checked("mapping", METRICS["mapping"], "not trained"))
    rows.append(_grounding_row(wm.distance(), distance_health, "distance", "distance"))
    if wm.distance(stoch_only=True).is_dir():
        rows.append(
            _grounding_row(wm.distance(True), distance_health, "distance", "distance-stoch")
        )
    return rows


def _grounding_row(stage: Path, judge: Any, kind: str, name: str) -> StageHealth:
    """The verdict of a grounding module's ``diagnostic.json`` (``kind``: mapping, distance)."""
    diagnostic = _read_json(stage / DIAGNOSTIC_FILE)
    if diagnostic is not None:
        return judge(diagnostic, name)
    metric = METRICS[kind]
    if (stage / CHECKPOINT_DIR).is_dir():
        return not_checked(name, metric, f"no {DIAGNOSTIC_FILE} (training unfinished)")
    return not_checked(name, metric, "not trained")


def aligner_rows(layout: RunLayout) -> list[StageHealth]:
    """One row per aligner of a FOUNDER run (one per VLM)."""
    metric = METRICS["aligner"]
    rows = []
    for path in sorted(layout.root.glob(f"{ALIGNER_PREFIX}*{ALIGNER_SUFFIX}")):
        identity = path.name[len(ALIGNER_PREFIX) : -len(ALIGNER_SUFFIX)]
        name = f"aligner {identity}"
        diagnostic = _read_json(layout.aligner_diagnostic(identity))
        if diagnostic is None:
            rows.append(not_checked(name, metric, "no diagnostic (trained before health checks)"))
        else:
            rows.append(aligner_health(diagnostic, name))
    return rows or [not_checked("aligner", metric, "not trained")]


def behaviour_rows(layout: RunLayout) -> list[StageHealth]:
    """One row per policy of a FOUNDER run (reward, prompt and seed)."""
    policies = sorted(p for p in layout.behaviors.glob("*") if p.is_dir())
    rows = [
        behaviour_health(read_metric(p / METRICS_FILE, "reward"), f"behaviour {p.name}")
        for p in policies
    ]
    return rows or [not_checked("behaviour", METRICS["behaviour"], "no policy learned yet")]


def run_health(run: str | Path) -> list[StageHealth]:
    """The health of every stage of ``run`` (a FOUNDER run or a world-model run), in pipeline
    order: world model, aligner(s), mapping(s), distance, behaviour policies.

    Raises:
        FileNotFoundError: ``run`` does not exist or is neither kind of run.
    """
    root = Path(run)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such run directory")
    layout = RunLayout(root)
    if layout.meta.is_file():
        wm_rows = world_model_rows(layout.wm) if layout.wm.root.is_dir() else []
        genrl = layout.world_model("genrl")
        if genrl.root.is_dir():  # GenRL's own world model: its rows marked with its folder
            wm_rows += [
                replace(row, stage=f"{row.stage} [{genrl.root.name}]")
                for row in world_model_rows(genrl)
                if row.healthy is not None or not row.stage.startswith("distance")
            ]
        wm_rows = wm_rows or world_model_rows(layout.wm)
        return [wm_rows[0], *aligner_rows(layout), *wm_rows[1:], *behaviour_rows(layout)]
    if _is_world_model_run(root):
        return world_model_rows(WorldModelRun(root))
    raise FileNotFoundError(
        f"{root} is not a run: neither a FOUNDER run ({layout.meta.name}) nor a world-model "
        f"run ({CONFIG_FILE} and {CHECKPOINT_DIR}/)"
    )


def summarize_run_health(layout: RunLayout, progress: bool) -> None:
    """Every stage's health of a FOUNDER run in one screen: logged to ``founder_gym``, and
    printed when ``progress`` is on (one copy under torchrun)."""
    import logging

    from founder_gym.common import distributed
    from founder_gym.common.health import format_health

    if not layout.meta.is_file():
        return
    table = f"stage health of {layout.root}\n{format_health(run_health(layout.root))}"
    logging.getLogger("founder_gym").info("%s", table)
    if progress and distributed.is_main():
        print(table)
