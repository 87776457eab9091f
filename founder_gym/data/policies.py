"""Data-collection policies: correlated random, intrinsically motivated exploration, and
privileged experts (stable-baselines3 trained online on the state with the task reward).

Each ``run_*`` function drives an :class:`EpisodeRecorder`-wrapped env until the recorder
has ``steps`` transitions (the last episode is finished, so it may exceed them a little).

Experts are stored as safetensors plus a JSON record (:func:`save_sb3_expert`) and read
back weights-only into a freshly built model (:func:`load_sb3_expert`): a dataset folder
never runs code. Legacy SB3 zips are read only through :func:`sb3_policy_weights`.
"""

from __future__ import annotations

import io
import json
import os
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from founder_gym.common.errors import CheckpointError
from founder_gym.data.recorder import EpisodeRecorder
from founder_gym.envs.wrappers import SB3ObservationWrapper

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


@dataclass(frozen=True)
class PolicyConfig:
    """Settings of the collection policies.

    Attributes:
        correlation: AR(1) coefficient of random continuous actions (0: white noise); for
            discrete actions, the probability of repeating the previous action.
        noise_scale: standard deviation of the random actions before clipping to [-1, 1].
        rnd_dim: output size of the random-network-distillation target.
        rnd_hidden: hidden width of the RND networks.
        rnd_lr: learning rate of the RND predictor.
        checkpoint_every: steps between expert checkpoints.
        sac_learning_starts: random steps before SAC updates.
        sac_net: hidden sizes of SAC's actor and critics.
        sac_batch: SAC minibatch size. With (128, 128) and 128 an update takes about 6 ms on
            2 CPU cores (SB3's defaults, (256, 256) and 256, take about 20 ms).
        ppo_steps: PPO rollout length.
    """

    correlation: float = 0.8
    noise_scale: float = 0.6
    rnd_dim: int = 32
    rnd_hidden: int = 128
    rnd_lr: float = 1e-3
    checkpoint_every: int = 10_000
    sac_learning_starts: int = 1_000
    sac_net: tuple[int, ...] = (128, 128)
    sac_batch: int = 128
    ppo_steps: int = 512


class CorrelatedRandomPolicy:
    """Temporally correlated random actions, so random data is not only jitter.

    Continuous: ``a_t = clip(rho * a_{t-1} + sqrt(1 - rho^2) * N(0, scale^2))``.
    Discrete: repeat the previous action with probability ``rho``, else draw uniformly.
    """

    def __init__(self, space: gym.Space, correlation: float, scale: float, seed: int) -> None:
        if not 0.0 <= correlation < 1.0:
            raise ValueError(f"correlation must be in [0, 1), got {correlation}")
        self.space = space
        self.rho = correlation
        self.scale = scale
        self.rng = np.random.default_rng(seed)
        self._last: Any = None

    def reset(self) -> None:
        """Forget the previous action (new episode)."""
        self._last = None

    def __call__(self) -> Any:
        """The next action."""
        if isinstance(self.space, gym.spaces.Discrete):
            if self._last is None or self.rng.random() >= self.rho:
                self._last = int(self.rng.integers(self.space.n))
            return self._last
        noise = self.rng.normal(0.0, self.scale, self.space.shape)
        if self._last is None:
            value = noise
        else:
            value = self.rho * self._last + np.sqrt(1 - self.rho**2) * noise
        self._last = np.clip(value, -1.0, 1.0)
        return self._last.astype(np.float32)


def run_random(env: EpisodeRecorder, steps: int, config: PolicyConfig, seed: int) -> None:
    """Collect ``steps`` transitions with :class:`CorrelatedRandomPolicy`."""
    policy = CorrelatedRandomPolicy(env.action_space, config.correlation, config.noise_scale, seed)
    episode = 0
    while env.steps_recorded < steps:
        env.reset(seed=seed + episode)
        policy.reset()
        episode += 1
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(policy())
            done = terminated or truncated


class RNDReward(gym.Wrapper):
    """Replace the reward by a random-network-distillation novelty bonus on the state.

    The bonus is the predictor's squared error against a fixed random target network,
    divided by a running standard deviation; the predictor takes one gradient step per env
    step on the new state. The task reward is never used.
    """

    def __init__(self, env: gym.Env, config: PolicyConfig, seed: int) -> None:
        super().__init__(env)
        import torch
        from torch import nn

        torch.manual_seed(seed)
        dim = int(np.prod(env.observation_space.shape))

        def mlp() -> nn.Module:
            return nn.Sequential(
                nn.Linear(dim, config.rnd_hidden),
                nn.ReLU(),
                nn.Linear(config.rnd_hidden, config.rnd_dim),
            )

        self._torch = torch
        self.target, self.predictor = mlp(), mlp()
        for p in self.target.parameters():
            p.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.predictor.parameters(), lr=config.rnd_lr)
        self._count, self._mean, self._m2 = 0, 0.0, 0.0
        self._obs_mean = np.zeros(dim)
        self._obs_m2 = np.ones(dim)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Step; return the novelty bonus as the reward."""
        obs, _, terminated, truncated, info = self.env.step(action)
        torch = self._torch
        self._count += 1
        flat = np.asarray(obs, np.float64).reshape(-1)
        delta = flat - self._obs_mean
        self._obs_mean += delta / self._count
        self._obs_m2 += delta * (flat - self._obs_mean)
        normed = (flat - self._obs_mean) / np.sqrt(self._obs_m2 / max(self._count, 2) + 1e-8)
        x = torch.as_tensor(np.clip(normed, -5, 5), dtype=torch.float32)[None]
        error = (self.predictor(x) - self.target(x)).pow(2).mean()
        self.optimizer.zero_grad()
        error.backward()
        self.optimizer.step()
        value = float(error.detach())
        d = value - self._mean
        self._mean += d / self._count
        self._m2 += d * (value - self._mean)
        std = np.sqrt(self._m2 / max(self._count - 1, 1)) + 1e-8
        return obs, value / std, terminated, truncated, info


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
    """``("ppo", PPO)`` for a discrete action space, else ``("sac", SAC)``."""
    from stable_baselines3 import PPO, SAC

    return ("ppo", PPO) if isinstance(space, gym.spaces.Discrete) else ("sac", SAC)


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


def sb3_expert(path: Path, env: gym.Env, seed: int, config: PolicyConfig) -> Any:
    """The model :func:`run_sb3` trains: resumed from ``path`` (see :func:`save_sb3_expert`);
    else from the policy weights of a legacy SB3 zip beside it (fresh optimisers, with a
    warning naming the file; ``num_timesteps`` from its ``data`` entry parsed as plain
    JSON, whose base64 pickles are never decoded); else new."""
    from founder_gym.common.checkpoint_io import load_weights

    if path.exists():
        return load_sb3_expert(path, env, seed)
    name, algorithm = sb3_algorithm(env.action_space)
    if name == "sac":
        built = {"learning_starts": config.sac_learning_starts}
    else:
        built = {"n_steps": config.ppo_steps}
    model = algorithm(SB3_POLICY, env, seed=seed, verbose=0, **built)
    legacy = path.with_suffix(LEGACY_SUFFIX)
    if legacy.exists():
        load_weights(model.policy, sb3_policy_weights(legacy), origin=str(legacy))
        try:
            with zipfile.ZipFile(legacy) as archive:
                steps = json.loads(archive.read("data")).get("num_timesteps")
        except (KeyError, ValueError, AttributeError):  # no data entry, not JSON, no object
            steps = 0
        model.num_timesteps = steps if type(steps) is int and steps >= 0 else 0
        warnings.warn(
            f"resuming from the policy weights of the legacy SB3 zip {legacy} with fresh "
            f"optimisers (its pickled parts are never loaded); checkpoints now go to {path}",
            stacklevel=2,
        )
    return model


def run_sb3(
    env: EpisodeRecorder,
    steps: int,
    config: PolicyConfig,
    seed: int,
    model_path: Path,
    intrinsic: bool,
    on_checkpoint: Callable[[Path], None] | None = None,
) -> Path:
    """Train SAC (continuous) or PPO (discrete) online on the privileged state while the
    recorder keeps every transition of the run (the training buffer, random to expert).

    Args:
        env: the recorded env.
        steps: transitions to record.
        config: policy settings.
        seed: SB3 seed.
        model_path: where the model is saved (``.safetensors`` and a ``.json`` record, see
            :func:`save_sb3_expert`); an existing one (or a legacy ``.zip`` beside it, see
            :func:`sb3_expert`) is loaded weights-only and its training continued.
        intrinsic: reward with :class:`RNDReward` instead of the task reward (``explore``).
        on_checkpoint: called with the path after each save.

    Returns:
        ``model_path``.

    Raises:
        ValueError: ``model_path`` does not end in ``.safetensors``.
        CheckpointError: the saved expert is unreadable or written for another model.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    if model_path.suffix != EXPERT_SUFFIX:
        raise ValueError(f"model_path must end in {EXPERT_SUFFIX}, got {model_path}")
    state_env: gym.Env = SB3ObservationWrapper(env, ("state",))
    if intrinsic:
        state_env = RNDReward(state_env, config, seed)
    state_env.reset(seed=seed)
    model = sb3_expert(model_path, state_env, seed, config)

    class _Budget(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.last_save = env.steps_recorded

        def _on_step(self) -> bool:
            if env.steps_recorded - self.last_save >= config.checkpoint_every:
                save_sb3_expert(model, model_path)
                self.last_save = env.steps_recorded
                if on_checkpoint is not None:
                    on_checkpoint(model_path)
            return env.steps_recorded < steps  # stops at an episode's end

    episode_cap = env.unwrapped.task_spec.episode_steps
    model.learn(
        total_timesteps=steps + 2 * episode_cap, callback=_Budget(), reset_num_timesteps=False
    )
    save_sb3_expert(model, model_path)
    return model_path
