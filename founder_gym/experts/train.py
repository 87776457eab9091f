"""A resumable expert training run: soft actor-critic (or CrossQ, ``ExpertConfig.algorithm``)
on the privileged state, physics only (the env is made with ``pixels=False`` where it has a
renderer).

A run directory ``RUN`` holds::

    RUN/config.json                    task, seed and ExpertConfig
    RUN/checkpoint/sac.safetensors     every network and log_alpha (CrossQ's too)
    RUN/checkpoint/optimizer.pt        the three Adam states (weights_only loadable)
    RUN/checkpoint/state.json          step, episodes, RNG states, recent returns
    RUN/replay/{start}.safetensors     the replay buffer in chunks (see .replay)
    RUN/snapshots/{task}-{pct}.safetensors (+ .json)  the actor at each snapshot fraction
    RUN/tb/                            TensorBoard
    RUN/summary.json                   written when the run is complete

Kill it at any moment and run the same command: it continues from the last checkpoint
with the same buffer, optimisers and RNG streams.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from safetensors.torch import save_file
from tqdm import tqdm

from founder_gym.common.checkpoint_io import load_weights, read_weights
from founder_gym.common.errors import CheckpointError
from founder_gym.experts.config import ExpertConfig
from founder_gym.experts.crossq import CrossQ
from founder_gym.experts.curriculum import max_tilt, tilted_orientation
from founder_gym.experts.evaluate import PIXEL_FREE, evaluate_expert
from founder_gym.experts.replay import ReplayBuffer
from founder_gym.experts.sac import SAC
from founder_gym.experts.store import ActorExpert, load_actor, save_actor
from founder_gym.tasks import get_task, normalized_score

CONFIG_FILE = "config.json"
CHECKPOINT_DIR = "checkpoint"
SNAPSHOT_DIR = "snapshots"
SUMMARY_FILE = "summary.json"
LOG_EVERY = 1_000
RECENT_EPISODES = 10
# The learner of each ExpertConfig.algorithm: the same actor, update and checkpoint interface.
LEARNERS: dict[str, type[SAC] | type[CrossQ]] = {"sac": SAC, "crossq": CrossQ}
# Config fields a run may change when it is resumed: how long it trains, how its training
# episodes are cut and how long its reset curriculum lasts (the buffer and the networks stay
# valid for each: they only change which episodes come next).
RESUMABLE_CHANGES = ("steps", "train_episode_steps", "tilt_curriculum")


def make_state_env(task: str, seed: int | None = None) -> gym.Env:
    """The task's env without rendering (``image`` stays zeros); only ``state`` is read."""
    import founder_gym.registry  # noqa: F401  (registers the ids)

    spec = get_task(task)
    kwargs: dict[str, Any] = {"pixels": False} if spec.domain in PIXEL_FREE else {}
    env = gym.make(spec.env_id, **kwargs)
    if not isinstance(env.action_space, gym.spaces.Box):
        raise ValueError(
            f"{task}: SAC experts need a continuous action space, got {env.action_space}"
        )
    env.reset(seed=seed)
    return env


def evaluate_actor(sac_or_actor: Any, task: str, episodes: int, seed: int) -> float:
    """Mean ground-truth return of the deterministic actor over ``episodes`` episodes."""
    actor = getattr(sac_or_actor, "actor", sac_or_actor)
    record = {"task": task, "state_dim": actor.net[0].in_features}
    return evaluate_expert(ActorExpert(actor, record), task, episodes, seed).mean_return


@dataclass
class TrainReport:
    """What a run did: ``steps`` reached, ``seconds`` of this call, the final evaluation."""

    task: str
    steps: int
    seconds: float
    eval_return: float | None = None
    eval_normalized: float | None = None
    snapshots: list[str] = field(default_factory=list)


def _write_checkpoint(run: Path, sac: SAC, state: dict[str, Any]) -> None:
    final, tmp, old = (
        run / f"{p}{CHECKPOINT_DIR}{s}" for p, s in (("", ""), (".", ".tmp"), (".", ".old"))
    )
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    save_file(
        {k: v.detach().contiguous() for k, v in sac.state_dict().items()},
        str(tmp / "sac.safetensors"),
    )
    torch.save({k: o.state_dict() for k, o in sac.optimizers().items()}, tmp / "optimizer.pt")
    (tmp / "state.json").write_text(json.dumps(state))
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)


def _read_checkpoint(run: Path, sac: SAC) -> dict[str, Any] | None:
    final, old = run / CHECKPOINT_DIR, run / f".{CHECKPOINT_DIR}.old"
    if not final.exists() and old.exists():  # a kill fell inside the replacement
        os.replace(old, final)
    if not final.exists():
        return None
    load_weights(sac, read_weights(final / "sac.safetensors"), origin=str(final))
    saved = torch.load(final / "optimizer.pt", weights_only=True)
    for name, optimizer in sac.optimizers().items():
        optimizer.load_state_dict(saved[name])
    return json.loads((final / "state.json").read_text())


def _check_run_config(run: Path, payload: dict[str, Any]) -> None:
    path = run / CONFIG_FILE
    payload = json.loads(json.dumps(payload))  # tuples as the JSON file holds them (lists)
    if path.exists():
        saved = json.loads(path.read_text())
        # Fields added since the run started take their defaults (what the run trained with).
        defaults = json.loads(json.dumps(ExpertConfig().to_json()))
        saved["config"] = {**defaults, **saved.get("config", {})}
        mine = {k: v for k, v in payload.items() if k != "config"}
        theirs = {k: v for k, v in saved.items() if k != "config"}
        free = dict.fromkeys(RESUMABLE_CHANGES)
        same_config = {**saved.get("config", {}), **free} == {**payload["config"], **free}
        if mine != theirs or not same_config:
            raise CheckpointError(
                f"{run} holds a run of {theirs} with config {saved.get('config')}; asked for "
                f"{mine} with {payload['config']} (only {', '.join(RESUMABLE_CHANGES)} may "
                "change: use another run dir)"
            )
    run.mkdir(parents=True, exist_ok=True)
    tmp = run / f".{CONFIG_FILE}.tmp"
    tmp.write_text(json.dumps(payload, indent=1))
    os.replace(tmp, path)


def train_expert(
    task: str,
    run: str | Path,
    config: ExpertConfig | None = None,
    seed: int = 0,
    progress: bool = True,
    init_from: str | Path | None = None,
) -> TrainReport:
    """Train (or continue) the expert of ``task`` in ``run`` up to ``config.steps``, with
    ``config.algorithm``'s learner (:data:`LEARNERS`).

    ``init_from``: an expert file (``.safetensors``, as :func:`.store.save_actor` writes) of
    the same state and action sizes and hidden layers, for example another task's expert of
    the same body, whose actor starts the run (a curriculum: running from walking). Its
    first ``config.learning_starts`` steps are acted by that actor and its first
    ``config.init_critic_updates`` updates train only the critics. The file is read when the
    run starts; a resumed run continues from its own checkpoint.

    Raises:
        ValueError: ``steps`` is not a multiple of ``checkpoint_every``, or a discrete task.
        CheckpointError: ``run`` holds another task, seed, config or ``init_from``, a
            damaged checkpoint, or ``init_from`` is not an expert of this network's shape.
    """
    from torch.utils.tensorboard import SummaryWriter

    config = config or ExpertConfig()
    if config.steps % config.checkpoint_every:
        raise ValueError(
            f"steps ({config.steps}) must be a multiple of checkpoint_every ({config.checkpoint_every})"
        )
    run = Path(run)
    get_task(task)
    init = None if init_from is None else str(init_from)
    payload: dict[str, Any] = {"task": task, "seed": seed, "config": config.to_json()}
    if init is not None:  # runs without one keep their config files as they were
        payload["init_from"] = init
    _check_run_config(run, payload)
    torch.set_num_threads(config.torch_threads)
    env = make_state_env(task)
    if config.train_move_speed is not None:  # a shaped training reward
        env.unwrapped.set_target_speed(config.train_move_speed)
    if config.train_low_foot is not None:  # cheetah stand on one foot only
        env.unwrapped.set_low_foot(config.train_low_foot)
    if config.train_still_speed is not None:  # cheetah stand staying in place
        env.unwrapped.set_still_speed(config.train_still_speed)
    if config.train_stand_power is not None:  # the stickman's posture weighs more
        env.unwrapped.set_stand_power(config.train_stand_power)
    state_dim = env.observation_space["state"].shape[0]
    action_dim = env.action_space.shape[0]
    torch.manual_seed(seed)
    sac = LEARNERS[config.algorithm](state_dim, action_dim, config)
    buffer = ReplayBuffer(config.steps, state_dim, action_dim)
    rng = np.random.default_rng(seed)
    saved = _read_checkpoint(run, sac)
    if saved is None and init is not None:
        _init_actor(sac, init, state_dim, action_dim, config)
    warm = init is not None
    step, episodes, recent, wall, evals, stopped = 0, 0, [], 0.0, [], False
    if saved is not None:
        step, episodes, recent = saved["step"], saved["episodes"], saved["recent"]
        wall = float(saved.get("wall_seconds", 0.0))
        evals, stopped = saved.get("evals", []), bool(saved.get("stopped_early", False))
        if not (stopped or step >= config.steps):  # a finished run needs no buffer
            buffer.load_chunks(run, config.checkpoint_every, step)
        rng.bit_generator.state = saved["numpy_rng"]
        torch.set_rng_state(torch.tensor(saved["torch_rng"], dtype=torch.uint8))
    if step < config.steps and not stopped:  # a larger budget: the old summary is stale
        (run / SUMMARY_FILE).unlink(missing_ok=True)
    report = TrainReport(task, step, 0.0)
    snapshot_steps = {round(f * config.steps): f for f in config.snapshots}
    writer = SummaryWriter(str(run / "tb"))
    start = time.perf_counter()
    bar = tqdm(
        total=config.steps, initial=step, desc=f"expert {task}", unit="step", disable=not progress
    )
    curriculum_steps = round(config.tilt_curriculum * config.steps)

    def reset() -> dict[str, Any]:
        """A training episode's first observation (tilted while the curriculum lasts)."""
        first, _ = env.reset(seed=int(rng.integers(2**31)))
        tilt = max_tilt(step, curriculum_steps)
        if tilt is not None:
            first = env.unwrapped.drop_at(tilted_orientation(tilt, rng))
        return first

    obs = reset()
    episode_return, episode_steps = 0.0, 0
    cut = config.train_episode_steps
    try:
        while step < config.steps and not stopped:
            state = obs["state"]
            if step < config.learning_starts and not warm:
                action = rng.uniform(-1.0, 1.0, action_dim).astype(np.float32)
            else:
                action = sac.actor.act(torch.as_tensor(state)[None], deterministic=False)[0].numpy()
            obs, reward, terminated, truncated, _ = env.step(action)
            buffer.add(state, action, reward, obs["state"], terminated)
            episode_return += reward
            episode_steps += 1
            truncated = truncated or (cut is not None and episode_steps >= cut)
            if terminated or truncated:
                episodes += 1
                recent = [*recent, episode_return][-RECENT_EPISODES:]
                writer.add_scalar("episode/return", episode_return, step)
                bar.set_postfix(ret=f"{np.mean(recent):.0f}")
                obs = reset()
                episode_return, episode_steps = 0.0, 0
            metrics = {}
            if step >= config.learning_starts:
                critic_only = warm and step < config.learning_starts + config.init_critic_updates
                for _ in range(config.updates_per_step):
                    metrics = sac.update(buffer.sample(config.batch_size, rng), not critic_only)
            step += 1
            bar.update(1)
            if metrics and step % LOG_EVERY == 0:
                for key, value in metrics.items():
                    writer.add_scalar(f"train/{key}", value, step)
            if step in snapshot_steps:
                report.snapshots.append(
                    str(_snapshot(run, sac, task, step, snapshot_steps[step], config, writer))
                )
            if step % config.checkpoint_every == 0:
                if config.stop_at is not None:
                    evals.append([step, _checkpoint_eval(run, sac, task, step, config, writer)])
                    stopped = len(evals) >= 2 and min(e[1] for e in evals[-2:]) >= config.stop_at
                    if stopped and step != config.steps:  # the run's final snapshot
                        report.snapshots.append(
                            str(_snapshot(run, sac, task, step, 1.0, config, writer))
                        )
                buffer.save_chunks(run, config.checkpoint_every)
                _write_checkpoint(
                    run,
                    sac,
                    {
                        "step": step,
                        "episodes": episodes,
                        "recent": recent,
                        "numpy_rng": rng.bit_generator.state,
                        "torch_rng": torch.get_rng_state().tolist(),
                        "wall_seconds": wall + time.perf_counter() - start,
                        "evals": evals,
                        "stopped_early": stopped,
                    },
                )
                # The next episode starts fresh after a resume: so does this one.
                obs = reset()
                episode_return, episode_steps = 0.0, 0
    finally:
        bar.close()
        writer.close()
        env.close()
    report.steps = step
    report.seconds = time.perf_counter() - start
    summary_path = run / SUMMARY_FILE
    if (step >= config.steps or stopped) and not summary_path.exists():
        final = run / SNAPSHOT_DIR / f"{task}-100.json"
        record = json.loads(final.read_text()) if final.exists() else {}
        summary = {
            "task": task,
            "algorithm": config.algorithm,
            "env_steps": step,
            "wall_seconds": wall + report.seconds,
            "stopped_early": stopped,
            "eval_return": record.get("eval_return"),
            "eval_normalized": record.get("eval_normalized"),
        }
        summary_path.write_text(json.dumps(summary, indent=1))
    if summary_path.exists():
        summary = json.loads(summary_path.read_text())
        report.eval_return, report.eval_normalized = (
            summary["eval_return"],
            summary["eval_normalized"],
        )
    return report


def _init_actor(sac: SAC, path: str, state_dim: int, action_dim: int, config: ExpertConfig) -> None:
    """Copy the actor of the expert file ``path`` into ``sac.actor`` (shapes checked)."""
    actor, record = load_actor(path)
    mine = (state_dim, action_dim, list(config.hidden))
    theirs = (int(record["state_dim"]), int(record["action_dim"]), list(record["hidden"]))
    if mine != theirs:
        raise CheckpointError(
            f"{path}: an actor of (state, action, hidden) {theirs} cannot start a run of {mine}"
        )
    sac.actor.load_state_dict(actor.state_dict())
    with torch.no_grad():
        sac.log_alpha.fill_(math.log(config.init_alpha_warm))


def _checkpoint_eval(
    run: Path, sac: SAC, task: str, step: int, config: ExpertConfig, writer: Any
) -> float:
    """Evaluate the actor at a checkpoint and keep it as ``snapshots/{task}-step{N}``;
    returns its normalised score."""
    score = evaluate_actor(sac, task, config.eval_episodes, seed=10_000)
    normalized = normalized_score(task, score)
    writer.add_scalar("eval/checkpoint_normalized", normalized, step)
    record = _actor_record(sac, task, step, step / config.steps, config, score, normalized)
    save_actor(sac.actor, record, run / SNAPSHOT_DIR / f"{task}-step{step:09d}.safetensors")
    return normalized


def _actor_record(
    sac: SAC,
    task: str,
    step: int,
    fraction: float,
    config: ExpertConfig,
    score: float,
    normalized: float,
) -> dict[str, Any]:
    return {
        "algorithm": config.algorithm,
        "task": task,
        "state_dim": sac.actor.net[0].in_features,
        "action_dim": sac.actor.net[-1].out_features // 2,
        "hidden": list(config.hidden),
        "log_std_bounds": list(config.log_std_bounds),
        "env_steps": step,
        "fraction": fraction,
        "eval_return": score,
        "eval_normalized": normalized,
        "eval_episodes": config.eval_episodes,
    }


def _snapshot(
    run: Path, sac: SAC, task: str, step: int, fraction: float, config: ExpertConfig, writer: Any
) -> Path:
    """Evaluate the actor and keep it as ``snapshots/{task}-{percent:03d}.safetensors``."""
    score = evaluate_actor(sac, task, config.eval_episodes, seed=10_000)
    normalized = normalized_score(task, score)
    writer.add_scalar("eval/return", score, step)
    writer.add_scalar("eval/normalized", normalized, step)
    record = _actor_record(sac, task, step, fraction, config, score, normalized)
    return save_actor(
        sac.actor, record, run / SNAPSHOT_DIR / f"{task}-{round(100 * fraction):03d}.safetensors"
    )
