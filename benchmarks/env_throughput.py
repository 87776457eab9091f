"""Agent steps per second of the task families, with and without pixels.

Usage: ``python benchmarks/env_throughput.py [--steps 500] [--tasks cheetah-run ...]
[--families dmc kitchen crafter]``

DMC table:
Columns:
    pixels      founder-gym env, 64x64 image rendered every agent step (fast render settings)
    no pixels   founder-gym env with ``pixels=False``
    bare        a plain dm_control loop (action repeat 2, one camera, same render settings)
    ratio       pixels / bare: the overhead of the gymnasium env around dm_control
    default GL  the bare loop with MuJoCo's default render settings (shadows, 4x MSAA)

Kitchen table: pixels (default proxy arm mesh), full arm mesh, no pixels, MuJoCo's default
render settings. Crafter table: random-policy steps/s including resets (deaths and
500-step truncations), and the time of one reset (world generation).

Targets on a 2-core CPU machine: >= 150 steps/s for cheetah and walker, >= 80 for
quadruped and stickman, >= 30 for kitchen, all with pixels, one process; >= 500 for Crafter
including resets.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np

import founder_gym
from founder_gym.envs.dmc_tasks import CAMERAS, make_dmc
from founder_gym.envs.rendering import FastCamera, RenderSettings
from founder_gym.tasks import DMC_DOMAINS, TASKS

ACTION_REPEAT = 2
IMAGE_SIZE = 64


def random_steps_rate(env: gym.Env, steps: int) -> float:
    """Random-action agent steps/s of a reset env, resets included."""
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def env_rate(env_id: str, steps: int, pixels: bool, **kwargs: Any) -> float:
    """Agent steps/s of ``gymnasium.make(env_id)``, resets included."""
    env = gym.make(env_id, pixels=pixels, **kwargs)
    env.reset(seed=0)
    rate = random_steps_rate(env, steps)
    env.close()
    return rate


def bare_rate(domain: str, task: str, steps: int, settings: RenderSettings) -> float:
    """Agent steps/s of a bare dm_control loop rendering one 64x64 frame per agent step."""
    env = make_dmc(domain, task, random=0)
    camera = FastCamera(env.physics, IMAGE_SIZE, IMAGE_SIZE, CAMERAS[domain], settings)
    env.reset()
    camera.render()  # first frame creates the GL context: not timed
    rng = np.random.default_rng(0)
    shape = env.action_spec().shape
    start = time.perf_counter()
    for _ in range(steps):
        action = rng.uniform(-1, 1, shape)
        for _ in range(ACTION_REPEAT):
            if env.step(action).last():
                env.reset()
        camera.render()
    rate = steps / (time.perf_counter() - start)
    camera.close()
    return rate


def best_of(repeats: int, fn: Callable[..., float], *args: Any, **kwargs: Any) -> float:
    """The highest rate of ``repeats`` runs (the least disturbed by other processes)."""
    return max(fn(*args, **kwargs) for _ in range(repeats))


def crafter_rates(env_id: str, steps: int) -> tuple[float, float]:
    """Random-policy steps/s including resets, and seconds per reset."""
    env = gym.make(env_id)
    env.reset(seed=0)  # the first reset compiles numba code: not timed
    rate = random_steps_rate(env, steps)
    start = time.perf_counter()
    for _ in range(5):
        env.reset()
    reset_s = (time.perf_counter() - start) / 5
    env.close()
    return rate, reset_s


def kitchen_table(names: list[str], steps: int, repeats: int, skip_default_gl: bool) -> None:
    """Print the kitchen table."""
    header = f"{'task':<20}{'pixels':>9}{'full mesh':>11}{'no pixels':>11}{'default GL':>12}"
    print(header)
    print("-" * len(header))
    best = partial(best_of, repeats)
    for name in names:
        env_id = founder_gym.get_task(name).env_id
        fast = best(env_rate, env_id, steps, pixels=True)
        full = best(env_rate, env_id, steps, pixels=True, robot_mesh="full")
        blind = best(env_rate, env_id, steps, pixels=False)
        slow = (
            float("nan")
            if skip_default_gl
            else env_rate(
                env_id, max(steps // 10, 5), True, render_settings=RenderSettings.mujoco_default()
            )
        )
        print(f"{name:<20}{fast:>9.1f}{full:>11.1f}{blind:>11.1f}{slow:>12.1f}")


def crafter_table(names: list[str], steps: int) -> None:
    """Print the Crafter table."""
    header = f"{'task':<26}{'steps/s incl. resets':>22}{'reset ms':>10}"
    print(header)
    print("-" * len(header))
    for name in names:
        rate, reset_s = crafter_rates(founder_gym.get_task(name).env_id, steps)
        print(f"{name:<26}{rate:>22.0f}{reset_s * 1000:>10.0f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=500, help="agent steps per measurement")
    parser.add_argument("--tasks", nargs="*", help="task names (default: all of each family)")
    parser.add_argument(
        "--families", nargs="*", default=["dmc", "kitchen", "crafter"], help="families to run"
    )
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--skip-default-gl", action="store_true", help="skip the slow columns")
    args = parser.parse_args()

    def pick(domains: tuple[str, ...]) -> list[str]:
        every = [n for n, s in TASKS.items() if s.domain in domains]
        return [n for n in every if not args.tasks or n in args.tasks]

    if "dmc" in args.families:
        dmc_table(pick(DMC_DOMAINS), args)
    if "kitchen" in args.families:
        print()
        kitchen_table(
            pick(("kitchen",)), max(args.steps // 5, 20), args.repeats, args.skip_default_gl
        )
    if "crafter" in args.families:
        print()
        crafter_table(pick(("crafter",)), max(args.steps * 4, 1000))


def dmc_table(names: list[str], args: argparse.Namespace) -> None:
    """Print the DMC table."""
    header = f"{'task':<18}{'pixels':>9}{'no pixels':>11}{'bare':>9}{'ratio':>8}{'default GL':>12}"
    print(header)
    print("-" * len(header))
    for name in names:
        spec = founder_gym.get_task(name)
        best = partial(best_of, args.repeats)
        with_px = best(env_rate, spec.env_id, args.steps, pixels=True)
        no_px = best(env_rate, spec.env_id, args.steps, pixels=False)
        bare = best(bare_rate, spec.domain, spec.task, args.steps, RenderSettings.fast())
        slow = (
            float("nan")
            if args.skip_default_gl
            else bare_rate(
                spec.domain, spec.task, max(args.steps // 5, 20), RenderSettings.mujoco_default()
            )
        )
        print(
            f"{name:<18}{with_px:>9.0f}{no_px:>11.0f}{bare:>9.0f}{with_px / bare:>8.2f}{slow:>12.0f}"
        )


if __name__ == "__main__":
    main()
