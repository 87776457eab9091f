"""Experts on disk: ``experts/{task}-{kind}.safetensors`` (policy weights, optimiser states,
``log_ent_coef``) and its JSON record ``.json`` (format, algorithm, hyper-parameters,
``num_timesteps``; also kept in the safetensors header), written atomically and read back
weights-only into a freshly built stable-baselines3 model: a dataset folder never runs code.
Legacy SB3 zips are read only through :func:`sb3_policy_weights` (``policy.pth``,
``weights_only=True``).
"""

from __future__ import annotations

import io
import json
import os
import warnings
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from founder_gym.common.errors import CheckpointError

if TYPE_CHECKING:
    import torch

EXPERT_SUFFIX = ".safetensors"
RECORD_SUFFIX = ".json"
LEGACY_SUFFIX = ".zip"
EXPERT_FORMAT = 1
RECORD_KEY = "founder_gym.expert"  # the safetensors metadata entry holding the record
RECORD_FIELDS = ("format", "algorithm", "policy", "hyperparameters", "num_timesteps")
SB3_POLICY = "MlpPolicy"
# Scalar constructor arguments a record keeps (read back from the built model; with
# ``net_arch`` they rebuild the same model).
_SB3_SHARED = ("batch_size", "learning_rate", "gamma", "ent_coef")
HYPERPARAMETERS = {
    "sac": ("learning_starts", "buffer_size", "tau", "gradient_steps", *_SB3_SHARED),
    "ppo": ("n_steps", "n_epochs", "gae_lambda", "vf_coef", "max_grad_norm", *_SB3_SHARED),
}


def sb3_policy_weights(path: Path) -> dict[str, torch.Tensor]:
    """The ``policy.pth`` state dict inside an SB3 model zip, read with
    ``torch.load(weights_only=True)`` (the zip's pickled parts are never loaded).

    Raises:
        CheckpointError: not a zip, no ``policy.pth``, or one that is not plain tensors
            (a pickle that would run code is refused, never executed).
    """
    import torch

    try:
        with zipfile.ZipFile(path) as archive, archive.open("policy.pth") as f:
            weights = torch.load(io.BytesIO(f.read()), weights_only=True)
    except Exception as error:  # zipfile, torch and the restricted unpickler raise their own
        raise CheckpointError(
            f"{path}: not an SB3 zip with weights-only policy.pth ({type(error).__name__}: {error})"
        ) from error
    if not isinstance(weights, dict) or any(not torch.is_tensor(v) for v in weights.values()):
        raise CheckpointError(f"{path}: policy.pth is not a state dict of tensors")
    return weights


def sb3_algorithm(space: gym.Space) -> tuple[str, Any]:
    """``("ppo", PPO)`` for an integer action space (``Discrete``, ``MultiDiscrete``: SAC
    takes only boxes), ``("sac", SAC)`` for a ``Box``.

    Raises:
        TypeError: another kind of space.
    """
    from stable_baselines3 import PPO, SAC

    if isinstance(space, (gym.spaces.Discrete, gym.spaces.MultiDiscrete)):
        return "ppo", PPO
    if isinstance(space, gym.spaces.Box):
        return "sac", SAC
    raise TypeError(f"no expert algorithm for action space {space}")


def _optimizers(model: Any, name: str) -> dict[str, torch.optim.Optimizer]:
    """The optimisers training continues with, by the name they are stored under."""
    if name == "ppo":
        return {"policy": model.policy.optimizer}
    found = {"actor": model.actor.optimizer, "critic": model.critic.optimizer}
    if model.ent_coef_optimizer is not None:  # the entropy coefficient is learned
        found["ent_coef"] = model.ent_coef_optimizer
    return found


def save_sb3_expert(model: Any, path: Path) -> Path:
    """Save an SB3 SAC/PPO model as ``path`` (safetensors) and its JSON record beside it.

    Tensors (``path``):
        - ``policy/<key>``: ``model.policy.state_dict()`` (SAC's actor, critic and critic
          target; PPO's actor-critic), e.g. ``policy/actor.mu.weight`` ``(A, H)``.
        - ``optimizer/<name>/<index>/<field>``: per-parameter optimiser state of ``actor``,
          ``critic`` and ``ent_coef`` (SAC) or ``policy`` (PPO); Adam's ``step`` is ``()``,
          ``exp_avg`` and ``exp_avg_sq`` are shaped like parameter ``index``. (Their
          learning rates and betas follow from the hyper-parameters.)
        - ``log_ent_coef`` ``(1,)``: SAC's learned log entropy coefficient.

    Record (``path.with_suffix(".json")``, and the same JSON in the safetensors metadata
    under :data:`RECORD_KEY`, which wins when a kill fell between the two atomic renames):
    ``format``, ``algorithm``, ``policy``, ``hyperparameters`` (the constructor arguments
    of :data:`HYPERPARAMETERS` and ``net_arch``) and ``num_timesteps``.
    """
    import torch
    from safetensors.torch import save
    from stable_baselines3 import PPO, SAC

    from founder_gym.data.storage import atomic_write_json

    if not isinstance(model, (SAC, PPO)):
        raise TypeError(f"expected an SB3 SAC or PPO model, got {type(model).__name__}")
    name = "sac" if isinstance(model, SAC) else "ppo"
    tensors = {f"policy/{k}": v for k, v in model.policy.state_dict().items()}
    optimizers = _optimizers(model, name)
    for label, optimizer in optimizers.items():
        for index, fields in optimizer.state_dict()["state"].items():
            for field, value in fields.items():
                tensors[f"optimizer/{label}/{index}/{field}"] = torch.as_tensor(value)
    if "ent_coef" in optimizers:
        tensors["log_ent_coef"] = model.log_ent_coef
    hyper = {key: getattr(model, key) for key in HYPERPARAMETERS[name]}
    hyper["net_arch"] = model.policy.net_arch
    record = {"format": EXPERT_FORMAT, "algorithm": name, "policy": SB3_POLICY}
    record |= {"hyperparameters": hyper, "num_timesteps": int(model.num_timesteps)}
    plain = {k: v.detach().cpu().clone().contiguous() for k, v in tensors.items()}
    data = save(plain, metadata={RECORD_KEY: json.dumps(record)})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:  # a kill leaves the previous file or the new one, never a part
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    atomic_write_json(path.with_suffix(RECORD_SUFFIX), record)
    return path


def _check_record(record: Any, path: Path) -> None:
    """Raise :class:`CheckpointError` naming ``path`` and the field a record gets wrong."""
    from founder_gym.common.checkpoint_io import require_keys

    if not isinstance(record, dict):
        raise CheckpointError(f"{path}: the expert record must be a JSON object, got {record!r}")
    require_keys(record, RECORD_FIELDS, path)
    name, steps, hyper = record["algorithm"], record["num_timesteps"], record["hyperparameters"]
    if (record["format"], record["policy"]) != (EXPERT_FORMAT, SB3_POLICY):
        raise CheckpointError(
            f"{path}: format {record['format']!r} of policy {record['policy']!r}; this "
            f"version reads format {EXPERT_FORMAT} of {SB3_POLICY!r}"
        )
    if name not in HYPERPARAMETERS or type(steps) is not int or steps < 0:
        raise CheckpointError(
            f"{path}: algorithm {name!r} (expected one of {sorted(HYPERPARAMETERS)}) with "
            f"num_timesteps {steps!r} (expected an integer >= 0)"
        )
    allowed = {*HYPERPARAMETERS[name], "net_arch"}
    if not isinstance(hyper, dict) or set(hyper) != allowed:
        raise CheckpointError(f"{path}: hyperparameters must be {sorted(allowed)}, got {hyper!r}")
    arch = hyper["net_arch"]
    layers = list(arch.values()) if isinstance(arch, dict) else [arch]
    if not all(type(hyper[key]) in (int, float, str) for key in HYPERPARAMETERS[name]) or not all(
        isinstance(sizes, list) and all(type(n) is int and n > 0 for n in sizes) for sizes in layers
    ):
        raise CheckpointError(f"{path}: hyperparameters must be scalars and net_arch layer sizes")


def read_expert(path: Path) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """The checked record and the tensors of an expert saved by :func:`save_sb3_expert`.

    Raises:
        CheckpointError: missing, not safetensors, or a record with a bad field.
    """
    from safetensors import safe_open

    if not path.is_file():
        raise CheckpointError(f"{path}: expert file is missing")
    try:
        with safe_open(str(path), "pt") as f:
            metadata = f.metadata() or {}
            tensors = {key: f.get_tensor(key) for key in f.keys()}  # noqa: SIM118
        record = json.loads(metadata[RECORD_KEY])
    except KeyError as error:
        raise CheckpointError(f"{path}: no {RECORD_KEY!r} record in its metadata") from error
    except Exception as error:  # safetensors and json raise their own types
        raise CheckpointError(f"{path}: not a readable expert safetensors ({error})") from error
    _check_record(record, path)
    sidecar = path.with_suffix(RECORD_SUFFIX)
    try:
        same = json.loads(sidecar.read_text()) == record
    except (OSError, ValueError):
        same = False
    if not same:
        warnings.warn(
            f"{sidecar} is missing or disagrees with the record inside {path} (a save "
            f"interrupted between the two files?); using the one inside {path}",
            stacklevel=2,
        )
    return record, tensors


def _load_optimizers(model: Any, name: str, saved: dict[str, torch.Tensor], path: Path) -> set[str]:
    """Load the saved optimiser states (and SAC's ``log_ent_coef``); the keys used."""
    import torch

    used = set()
    for label, optimizer in _optimizers(model, name).items():
        params = [p for g in optimizer.param_groups for p in g["params"]]
        state: dict[int, dict[str, torch.Tensor]] = {}
        prefix = f"optimizer/{label}/"
        for key in (k for k in saved if k.startswith(prefix)):
            index, _, field = key.removeprefix(prefix).partition("/")
            if not index.isdigit() or int(index) >= len(params) or not field:
                raise CheckpointError(f"{path}: unexpected key {key!r}")
            value, shape = saved[key], tuple(params[int(index)].shape)
            if value.dim() and tuple(value.shape) != shape:
                raise CheckpointError(
                    f"{path}: key {key!r} has shape {tuple(value.shape)}, its parameter {shape}"
                )
            state.setdefault(int(index), {})[field] = value
            used.add(key)
        groups = optimizer.state_dict()["param_groups"]  # rebuilt from the hyper-parameters
        optimizer.load_state_dict({"state": state, "param_groups": groups})
    if name == "sac" and model.ent_coef_optimizer is not None:
        value, shape = saved.get("log_ent_coef"), tuple(model.log_ent_coef.shape)
        if value is None or tuple(value.shape) != shape:
            found = "is missing" if value is None else f"has shape {tuple(value.shape)}"
            raise CheckpointError(f"{path}: key 'log_ent_coef' {found}, expected {shape}")
        with torch.no_grad():
            model.log_ent_coef.copy_(value)
        used.add("log_ent_coef")
    return used


def load_sb3_expert(
    path: Path, env: gym.Env, seed: int = 0, device: str = "auto", training: bool = True
) -> Any:
    """A fresh SB3 model built from the record of ``path``, with its weights, optimiser
    states (``training``) and ``num_timesteps``; nothing is unpickled.

    Raises:
        CheckpointError: an unreadable file, a record with a bad field, an algorithm the
            env's action space does not take, or a key or shape the model does not have.
    """
    from founder_gym.common.checkpoint_io import load_weights

    record, tensors = read_expert(path)
    name, algorithm = sb3_algorithm(env.action_space)
    if record["algorithm"] != name:
        raise CheckpointError(
            f"{path}: a {record['algorithm']} expert; action space {env.action_space} needs {name}"
        )
    kwargs = dict(record["hyperparameters"])
    kwargs["policy_kwargs"] = {"net_arch": kwargs.pop("net_arch")}
    try:
        model = algorithm(SB3_POLICY, env, seed=seed, verbose=0, device=device, **kwargs)
    except (AssertionError, TypeError, ValueError) as error:
        raise CheckpointError(f"{path}: cannot build its {name} ({error})") from error
    policy = {k.removeprefix("policy/"): v for k, v in tensors.items() if k.startswith("policy/")}
    load_weights(model.policy, policy, origin=f"{path} (policy/)")
    model.num_timesteps = record["num_timesteps"]
    if training:
        used = _load_optimizers(model, name, tensors, path)
        left = sorted(set(tensors) - used - {f"policy/{k}" for k in policy})
        if left:
            raise CheckpointError(f"{path}: unexpected key {left[0]!r} ({len(left)} unexpected)")
    return model
