"""Pretraining bundles: a FOUNDER run's shared pretraining as a few files to ship or copy.

A bundle ``B`` (written by :func:`export_pretraining`, ``founder-gym pretrain export``)::

    B/pretraining.json           domain, preset, VLM identity, the source dataset's summary,
                                 and per stage its steps, config and weights file
    B/wm.safetensors             the world model (floating tensors in ``dtype``)
    B/mapping.safetensors        Q(z | e) of the bundle's VLM
    B/distance.safetensors       D(z_t, z_g)
    B/aligner.safetensors        the text -> video aligner (copied as trained)
    B/aligner.diagnostic.json    its held-out diagnostic (when the run has one)
    B/{stage}.{file}             each stage's held-out health record (wm.eval.json,
                                 mapping.diagnostic.json, distance.diagnostic.json)

:func:`install_pretraining` writes those stages into a fresh run directory as finished
checkpoints for another dataset of the same domain, image size and action space (the
encodings and clip embeddings of that dataset are then computed as usual). An installed
stage has no optimiser state: it is final, and asking it for more steps is an error.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from founder_gym.common.errors import CheckpointError
from founder_gym.common.run_layout import RunLayout
from founder_gym.common.training_state import (
    CHECKPOINT_DIR,
    CONFIG_FILE,
    STATE_FILE,
    WEIGHTS_FILE,
    read_run_config,
    read_state,
)
from founder_gym.data.dataset import OfflineDataset
from founder_gym.data.storage import DatasetError

BUNDLE_FILE = "pretraining.json"
BUNDLE_FORMAT = 1
# The stages a bundle holds, each with its weights file inside the bundle.
BUNDLE_STAGES = ("wm", "mapping", "distance")
# The stages (besides the aligner) that depend on the VLM: retrained when regrounding.
VLM_STAGES = ("mapping",)
ALIGNER_FILE = "aligner.safetensors"
ALIGNER_DIAGNOSTIC_FILE = "aligner.diagnostic.json"
# Each stage's held-out health record (read by `founder-gym doctor` and the report).
HEALTH_FILES = {"wm": "eval.json", "mapping": "diagnostic.json", "distance": "diagnostic.json"}
DTYPES = {"float16": torch.float16, "bfloat16": torch.bfloat16, "float32": torch.float32}
# What another dataset must share with the bundle's source dataset.
COMPATIBLE_KEYS = ("domain", "image_size", "action_dim", "actions")


def _stage_dirs(layout: RunLayout, vlm_identity: str) -> dict[str, Path]:
    wm = layout.wm
    return {"wm": wm.root, "mapping": wm.mapping(vlm_identity), "distance": wm.distance()}


def read_bundle(bundle: str | Path) -> dict[str, Any]:
    """The manifest of the bundle at ``bundle``.

    Raises:
        CheckpointError: no manifest there, or one of another format.
    """
    path = Path(bundle) / BUNDLE_FILE
    if not path.is_file():
        raise CheckpointError(f"{bundle}: not a pretraining bundle ({path} is missing)")
    manifest = json.loads(path.read_text())
    if manifest.get("format") != BUNDLE_FORMAT:
        raise CheckpointError(
            f"{path}: bundle format {manifest.get('format')!r}, this version reads {BUNDLE_FORMAT}"
        )
    missing = [s for s in BUNDLE_STAGES if s not in manifest.get("stages", {})]
    if missing:
        raise CheckpointError(f"{path}: the bundle has no stages {missing}")
    return manifest


def export_pretraining(
    run_dir: str | Path,
    out: str | Path,
    vlm_identity: str | None = None,
    dtype: str = "float16",
    note: str = "",
) -> Path:
    """Write the shared pretraining of FOUNDER run ``run_dir`` (world model, mapping of
    ``vlm_identity``, distance, aligner) as a bundle in ``out``; returns its manifest path.

    Args:
        run_dir: a FOUNDER run whose world model, mapping and distance have checkpoints.
        out: the bundle folder (created; an existing bundle there is replaced).
        vlm_identity: the VLM whose mapping and aligner go in (default: the run's).
        dtype: storage type of floating tensors (``float16`` halves the files).
        note: free text stored in the manifest (how the run was made).

    Raises:
        CheckpointError: the run lacks a stage or its record.
        ValueError: an unknown ``dtype`` or a tensor that does not fit it.
    """
    if dtype not in DTYPES:
        raise ValueError(f"dtype must be one of {sorted(DTYPES)}, got {dtype!r}")
    layout = RunLayout(Path(run_dir))
    if not layout.meta.is_file():
        raise CheckpointError(f"{run_dir}: not a FOUNDER run ({layout.meta} is missing)")
    meta = json.loads(layout.meta.read_text())
    identity = vlm_identity or meta["vlm"]
    aligner = layout.aligner(identity)
    if not aligner.is_file():
        raise CheckpointError(f"{run_dir}: no aligner for VLM {identity!r} ({aligner})")
    out = Path(out)
    tmp = out.with_name(f".{out.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    stages = {}
    for name, stage in _stage_dirs(layout, identity).items():
        config, steps = read_run_config(stage, name), int(read_state(stage)["step"])
        if name == "wm":  # another dataset is recorded at install; keep what must match
            config["dataset"] = {k: config["dataset"].get(k) for k in COMPATIBLE_KEYS}
        weights = load_file(str(stage / CHECKPOINT_DIR / WEIGHTS_FILE))
        save_file(_cast(weights, DTYPES[dtype], stage), str(tmp / f"{name}.safetensors"))
        stages[name] = {"steps": steps, "config": config, "weights": f"{name}.safetensors"}
        if (stage / HEALTH_FILES[name]).is_file():
            stages[name]["health"] = f"{name}.{HEALTH_FILES[name]}"
            shutil.copyfile(stage / HEALTH_FILES[name], tmp / stages[name]["health"])
    shutil.copyfile(aligner, tmp / ALIGNER_FILE)
    if layout.aligner_diagnostic(identity).is_file():
        shutil.copyfile(layout.aligner_diagnostic(identity), tmp / ALIGNER_DIAGNOSTIC_FILE)
    source = meta.get("dataset_summary") or {}
    manifest = {
        "format": BUNDLE_FORMAT,
        "domain": meta["domain"],
        "preset": meta["preset"],
        "vlm": identity,
        "pretraining_seed": meta.get("pretraining_seed"),
        "dtype": dtype,
        "source_dataset": {**source, "root": Path(source.get("root", "")).name},
        "stages": stages,
        "note": note,
    }
    (tmp / BUNDLE_FILE).write_text(json.dumps(manifest, indent=2))
    if out.exists():
        shutil.rmtree(out)
    os.replace(tmp, out)
    return out / BUNDLE_FILE


def _cast(weights: dict[str, torch.Tensor], dtype: torch.dtype, stage: Path) -> dict:
    cast = {}
    for key, value in weights.items():
        if value.is_floating_point():
            value = value.to(dtype)
            if not torch.isfinite(value).all():
                raise ValueError(f"{stage}: tensor {key!r} does not fit {dtype}")
        cast[key] = value.contiguous()
    return cast


def install_pretraining(
    bundle: str | Path,
    run_dir: str | Path,
    data: OfflineDataset,
    vlm_identity: str,
    preset: str,
    stage_steps: dict[str, int] | None = None,
    reground: bool = False,
) -> dict[str, int]:
    """Write the bundle's stages into ``run_dir`` as finished checkpoints for ``data``;
    returns the stage steps a :class:`~founder_gym.agents.Founder` must ask for to use them
    (``stage_steps`` with the bundle's ``wm``, ``mapping`` and ``distance`` steps).

    Stages the run already holds are left as they are (nothing written is replaced).

    With ``reground``, a bundle of another VLM than ``vlm_identity`` is accepted: only its
    VLM-independent stages (world model and distance) are installed, and the aligner and
    mapping are left for the run to train for ``vlm_identity`` (``stage_steps``'s mapping
    budget, or the preset's).

    Raises:
        CheckpointError: not a bundle.
        DatasetError: ``data`` differs from the bundle's source dataset in domain, image
            size or action space.
        ValueError: another VLM (without ``reground``) or preset than the bundle's, or
            ``stage_steps`` asking an installed stage for more steps than it has.
    """
    from founder_gym.worldmodel.trainer import dataset_summary

    bundle = Path(bundle)
    manifest = read_bundle(bundle)
    grounded = manifest["vlm"] == vlm_identity  # the bundle's aligner and mapping fit
    checks = (("preset", preset),) if reground else (("vlm", vlm_identity), ("preset", preset))
    for key, given in checks:
        if manifest[key] != given:
            raise ValueError(
                f"{bundle}: the bundle was pretrained with {key} {manifest[key]!r}, "
                f"the agent has {given!r}"
            )
    summary = dataset_summary(data)
    for key in COMPATIBLE_KEYS:
        if manifest["source_dataset"].get(key) != summary[key]:
            raise DatasetError(
                f"{bundle}: the bundle was pretrained on data with {key}="
                f"{manifest['source_dataset'].get(key)!r}; {data.root} has {summary[key]!r}"
            )
    steps = dict(stage_steps or {})
    installed = [n for n in BUNDLE_STAGES if grounded or n not in VLM_STAGES]
    for name in installed:
        have = manifest["stages"][name]["steps"]
        if steps.get(name, have) > have:
            raise ValueError(
                f"{bundle}: stage {name!r} was trained {have} steps and cannot be trained "
                f"further (a bundle has no optimiser state); asked {steps[name]}. Pretrain in "
                "a run directory without the bundle instead"
            )
        steps[name] = have
    layout = RunLayout(Path(run_dir))
    layout.root.mkdir(parents=True, exist_ok=True)
    if not layout.meta.exists():
        meta = {
            "domain": manifest["domain"],
            "preset": preset,
            "vlm": vlm_identity,
            "dataset": summary["root"],
            "dataset_summary": summary,
            "pretraining_seed": manifest.get("pretraining_seed"),
            "installed_from": str(bundle.resolve()),
        }
        layout.meta.write_text(json.dumps(meta, indent=2))
    for name, stage in _stage_dirs(layout, vlm_identity).items():
        if name not in installed:
            continue
        entry = manifest["stages"][name]
        config = dict(entry["config"])
        if name == "wm":
            config["dataset"] = summary
        health = (bundle / entry["health"], HEALTH_FILES[name]) if "health" in entry else None
        _install_stage(stage, bundle / entry["weights"], config, entry["steps"], bundle, health)
    if grounded and not layout.aligner(vlm_identity).exists():
        shutil.copyfile(bundle / ALIGNER_FILE, layout.aligner(vlm_identity))
        if (bundle / ALIGNER_DIAGNOSTIC_FILE).is_file():
            shutil.copyfile(
                bundle / ALIGNER_DIAGNOSTIC_FILE, layout.aligner_diagnostic(vlm_identity)
            )
    return steps


def _install_stage(
    stage: Path,
    weights: Path,
    config: dict,
    steps: int,
    bundle: Path,
    health: tuple[Path, str] | None,
) -> None:
    """One finished checkpoint (fp32 weights, ``step``, the health record ``health``: its
    file in the bundle and its name in the stage) in ``stage``, unless it has one."""
    if (stage / CHECKPOINT_DIR).exists() or (stage / CONFIG_FILE).exists():
        return
    tensors = {
        k: (v.float() if v.is_floating_point() else v) for k, v in load_file(str(weights)).items()
    }
    tmp = stage.with_name(f".{stage.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / CHECKPOINT_DIR).mkdir(parents=True)
    save_file(tensors, str(tmp / CHECKPOINT_DIR / WEIGHTS_FILE))
    state = {"step": steps, "installed_from": str(bundle.resolve())}
    (tmp / CHECKPOINT_DIR / STATE_FILE).write_text(json.dumps(state, indent=2))
    (tmp / CONFIG_FILE).write_text(json.dumps(config, indent=2, sort_keys=True))
    if health is not None:
        shutil.copyfile(health[0], tmp / health[1])
    if stage.exists():  # a folder with neither config nor checkpoint: keep what it holds
        for child in stage.iterdir():
            os.replace(child, tmp / child.name)
        stage.rmdir()
    stage.parent.mkdir(parents=True, exist_ok=True)
    os.replace(tmp, stage)
