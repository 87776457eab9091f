"""``make demo``: the whole pipeline on the embedded defaults, about 30 minutes on 2 cores.

1. collect a small reward-free cheetah dataset (random, RND exploration, SAC training runs);
2. pretrain FOUNDER's stages: world model, encoding, mini-VLM clip embeddings, aligner,
   mapping function, temporal-distance predictor;
3. learn "standing on the floor like a human" and "running like a quadruped" in imagination;
4. train the offline TD3 baseline (VLM rewards) for one of them;
5. evaluate FOUNDER, TD3 and a random policy with the tasks' ground-truth rewards, print the
   comparison table and write the run's report.

Every stage shows progress and is skipped when its output exists, so a second run reuses
what the first finished (and a stopped run continues where it stopped).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from founder_gym.data.recipes import Part

DEMO_STAGE_STEPS = {
    "wm": 250,
    "aligner": 500,
    "mapping": 1000,
    "distance": 500,
    "behavior": 300,
    "universal": 300,
}
# Prompts in no task table's wording, answered zero-shot by the universal policy: (prompt,
# the task whose ground-truth reward scores it).
DEMO_UNIVERSAL_PROMPTS: tuple[tuple[str, str], ...] = (
    ("a cheetah rearing up on its hind legs", "cheetah-stand"),
)
DEMO_PARTS = (
    Part("random", "cheetah-stand", 3000),
    Part("explore", "cheetah-stand", 3000),
    Part("expert", "cheetah-stand", 7000),
    Part("expert", "cheetah-run", 7000),
)


@dataclass(frozen=True)
class DemoConfig:
    """Settings of the demo job (the defaults are the ~30-minute CPU demo).

    Attributes:
        out_dir: dataset, FOUNDER run, agents, results and report all go under it.
        domain: the domain of every task.
        parts: what the dataset holds (policy, task, transitions).
        tasks: the tasks FOUNDER learns from their paper prompts (and is evaluated on).
        td3_task: the task the TD3 baseline learns.
        preset: FOUNDER's preset (network sizes); ``stage_steps`` sets the budgets.
        stage_steps: gradient steps per FOUNDER stage.
        td3_preset, td3_steps: the TD3 baseline's preset and gradient steps.
        universal_prompts: (prompt, task) pairs the universal policy (trained on the same
            pretraining, ``stage_steps["universal"]`` steps) answers zero-shot, scored with
            the task's ground-truth reward; it is also evaluated on each task's own prompt.
            Empty: no universal policy.
        episodes: evaluation episodes per agent and task.
        seed: seed of collection, training and evaluation.
        image_size: pixels per image side.
        env_kwargs: passed to every environment (collection and evaluation).
        vlm, vlm_kwargs: the VLM (default the embedded mini model).
    """

    out_dir: Path = Path("runs/demo")
    domain: str = "cheetah"
    parts: tuple[Part, ...] = DEMO_PARTS
    tasks: tuple[str, ...] = ("cheetah-stand", "cheetah-run")
    td3_task: str = "cheetah-run"
    preset: str = "small"
    stage_steps: dict[str, int] = field(default_factory=lambda: dict(DEMO_STAGE_STEPS))
    td3_preset: str = "small"
    td3_steps: int = 300  # about 1.9 s per step on 2 cores (batch 256, DrQ encoder)
    universal_prompts: tuple[tuple[str, str], ...] = DEMO_UNIVERSAL_PROMPTS
    episodes: int = 3
    seed: int = 0
    image_size: int = 64
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    vlm: Any = "mini"
    vlm_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from founder_gym.tasks import get_task

        for prompt, task in self.universal_prompts:
            if get_task(task).domain != self.domain or not prompt.strip():
                raise ValueError(
                    f"universal prompt {prompt!r} must be text scored on a {self.domain} task, "
                    f"got task {task!r}"
                )
        if self.td3_task not in self.tasks:
            raise ValueError(f"td3_task {self.td3_task!r} is not one of the tasks {self.tasks}")
        if self.episodes < 1 or self.td3_steps < 1:
            raise ValueError(
                f"episodes and td3_steps must be >= 1, got {self.episodes}, {self.td3_steps}"
            )


def _dataset(config: DemoConfig, console: Console) -> Any:
    from founder_gym.data.collect import collect
    from founder_gym.data.dataset import OfflineDataset

    root = Path(config.out_dir) / "datasets" / f"demo-{config.domain}-v0"
    wanted = sum(p.steps for p in config.parts)
    if root.exists() and OfflineDataset(root).total_steps >= wanted:
        console.print(f"[1/6] dataset: reusing {root}")
    else:
        console.print(f"[1/6] dataset: collecting {wanted} steps into {root}")
        collect(
            config.domain,
            list(config.parts),
            root,
            seed=config.seed,
            image_size=config.image_size,
            env_kwargs=config.env_kwargs,
        )
    return OfflineDataset(root)


def _founder_agents(config: DemoConfig, data: Any, console: Console) -> dict[str, Path]:
    from founder_gym.agents import Founder
    from founder_gym.tasks import get_task

    out = Path(config.out_dir)
    agents = {}
    agent = Founder(
        config.domain,
        vlm=config.vlm,
        vlm_kwargs=config.vlm_kwargs,
        preset=config.preset,
        run_dir=out / "founder",
        seed=config.seed,
        stage_steps=config.stage_steps,
    )
    console.print(f"[2/6] FOUNDER pretraining in {agent.run} ({config.stage_steps})")
    agent.pretrain(data)
    for task in config.tasks:
        path = out / "agents" / f"founder-{task}"
        if not (path / "agent.json").is_file():
            prompt = get_task(task).prompt
            console.print(f"[3/6] FOUNDER behaviour for {prompt!r}")
            agent.learn_prompt(prompt)
            agent.save(path)
        agents[task] = path
    return agents


def _universal_agent(config: DemoConfig, data: Any, console: Console) -> Path | None:
    from founder_gym.agents import Founder

    if not config.universal_prompts:
        return None
    path = Path(config.out_dir) / "agents" / "founder-universal"
    if (path / "agent.json").is_file():
        console.print(f"[4/6] universal policy: reusing {path}")
        return path
    agent = Founder(
        config.domain,
        vlm=config.vlm,
        vlm_kwargs=config.vlm_kwargs,
        preset=config.preset,
        run_dir=Path(config.out_dir) / "founder",
        seed=config.seed,
        stage_steps=config.stage_steps,
    )
    console.print("[4/6] the universal policy (goals from the dataset, any prompt at rollout)")
    agent.pretrain(data).learn_universal()
    return agent.save(path)


def _universal_prompts(config: DemoConfig, path: Path) -> list[list[str]]:
    """The universal policy told each of ``config.universal_prompts``: table rows."""
    from founder_gym.agents.kinds import load_agent
    from founder_gym.eval.evaluate import evaluate
    from founder_gym.tasks import get_task

    rows = []
    for prompt, task in config.universal_prompts:
        env_id = get_task(task).env_id
        slug = "".join(c if c.isalnum() else "-" for c in prompt.lower()).strip("-")
        target = path / "prompts" / f"{slug}-{task}-seed{config.seed}.json"
        if not target.is_file():
            policy = load_agent(path, env_id, config.env_kwargs)
            result = evaluate(
                policy,
                env_id,
                prompt=prompt,
                n_episodes=config.episodes,
                seed=config.seed,
                env_kwargs=config.env_kwargs,
            )
            target.parent.mkdir(parents=True, exist_ok=True)
            kept = {k: result[k] for k in ("env_id", "returns", "normalized", "mean_normalized")}
            target.write_text(json.dumps({"prompt": prompt, **kept}, indent=2))
        record = json.loads(target.read_text())
        rows.append([prompt, task, f"{record['mean_normalized']:.3f}"])
    return rows


def _td3_agent(config: DemoConfig, data: Any, console: Console) -> Path:

    from founder_gym.baselines.td3 import OfflineTD3, preset
    from founder_gym.tasks import get_task

    path = Path(config.out_dir) / "agents" / f"td3-{config.td3_task}"
    if (path / "td3.json").is_file():
        console.print(f"[5/6] TD3: reusing {path}")
        return path
    prompt = get_task(config.td3_task).prompt
    console.print(f"[5/6] offline TD3 with VLM rewards for {prompt!r}")
    td3 = OfflineTD3(
        config.domain,
        vlm=config.vlm,
        vlm_kwargs=config.vlm_kwargs,
        config=preset(config.td3_preset, steps=config.td3_steps, seed=config.seed),
    )
    td3.learn(data, prompt, log_dir=path / "tb")
    return td3.save(path)


def _evaluate_all(
    config: DemoConfig,
    founder: dict[str, Path],
    td3: Path,
    universal: Path | None,
    console: Console,
) -> list[Path]:
    from founder_gym.agents.kinds import load_agent
    from founder_gym.agents.random_agent import RandomPolicy
    from founder_gym.eval.evaluate import evaluate, write_evaluation
    from founder_gym.tasks import get_task

    out = Path(config.out_dir)
    jobs: list[tuple[Path, str]] = [(founder[t], t) for t in config.tasks]
    jobs.append((td3, config.td3_task))
    if universal is not None:
        jobs += [(universal, t) for t in config.tasks]
    randoms = []
    for task in config.tasks:
        path = RandomPolicy.save_seed(out / "agents" / f"random-{task}", config.seed)
        randoms.append(path)
        jobs.append((path, task))
    console.print(f"[6/6] evaluating {len(jobs)} agents, {config.episodes} episodes each")
    for path, task in jobs:
        env_id = get_task(task).env_id
        target = path / "eval" / f"{Path(env_id).name}-seed{config.seed}.json"
        if target.is_file():
            continue
        policy = load_agent(path, env_id, config.env_kwargs)
        result = evaluate(
            policy,
            env_id,
            n_episodes=config.episodes,
            seed=config.seed,
            env_kwargs=config.env_kwargs,
            video_dir=path / "videos",
        )
        write_evaluation(path, result, config.seed)
    return [*founder.values(), td3, *([universal] if universal else []), *randoms]


def _table(result: dict[str, Any]) -> Table:
    table = Table(title="normalized score (mean +- std over seeds; 1 = expert, 0 = random)")
    table.add_column("task")
    for method in result["methods"]:
        table.add_column(method, justify="right")
    for row, cells in result["cells"].items():
        values = []
        for method in result["methods"]:
            cell = cells[method]
            values.append("-" if cell is None else f"{cell['mean']:.3f}")
        table.add_row(row, *values)
    return table


def run_demo(config: DemoConfig | None = None, console: Console | None = None) -> Path:
    """Run (or finish) the demo; returns the report's path."""
    from founder_gym.eval.compare import comparison, to_markdown
    from founder_gym.eval.plots import plot_comparison
    from founder_gym.eval.report import write_report

    config = config or DemoConfig()
    console = console or Console()
    start = time.perf_counter()
    data = _dataset(config, console)
    founder = _founder_agents(config, data, console)
    universal = _universal_agent(config, data, console)
    td3 = _td3_agent(config, data, console)
    agents = _evaluate_all(config, founder, td3, universal, console)
    result = comparison(agents, [t.removesuffix("-v0") for t in config.tasks])
    results = Path(config.out_dir) / "results"
    results.mkdir(parents=True, exist_ok=True)
    (results / "comparison.md").write_text(to_markdown(result) + "\n")
    (results / "comparison.json").write_text(json.dumps(result, indent=2))
    plot_comparison(result, results / "comparison.png")
    report = write_report(Path(config.out_dir) / "founder", agents)
    console.print(_table(result))
    if universal is not None:
        prompts = Table(title="the universal policy on prompts in no task table's wording")
        for name in ("prompt", "scored on", "normalized"):
            prompts.add_column(name, justify="right" if name == "normalized" else "left")
        for row in _universal_prompts(config, universal):
            prompts.add_row(*row)
        console.print(prompts)
    console.print(
        f"demo finished in {time.perf_counter() - start:.0f} s; "
        f"table: {results / 'comparison.md'}; report: {report}"
    )
    return report
