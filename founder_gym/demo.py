"""``make demo``: the whole pipeline on the embedded defaults, within 40 minutes on 2 cores.

1. collect a small reward-free cheetah dataset with the shipped experts (random, RND
   exploration, the experts' early, middle and final policies);
2. FOUNDER's shared pretraining: by default the shipped cheetah bundle
   (``founder_gym/pretrained/cheetah-small``: world model, mapping, distance and aligner
   trained on ``cpu-small-cheetah-v0``, see its ``pretraining.json``) is installed and only
   the dataset's encodings and clip embeddings are computed; ``from_scratch`` trains every
   stage on the demo's dataset instead (its world model alone about 25 minutes on 2 cores);
3. learn "standing on the floor like a human" and "running like a quadruped" in imagination,
   and the universal policy;
4. train the offline TD3 baseline (VLM rewards) on the same tasks;
5. evaluate FOUNDER, the universal policy, TD3 and a random policy with the tasks'
   ground-truth rewards, print the comparison table and write the run's report.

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
from founder_gym.vlm.evaluate import PARAPHRASES

# The shipped cheetah pretraining (``founder-gym pretrain export`` of a run with
# ``wm=3000 mapping=1500 distance=1000`` on cpu-small-cheetah-v0; its pretraining.json).
SHIPPED_PRETRAINING = Path(__file__).parent / "pretrained" / "cheetah-small"
# Behaviour budgets; the pretraining budgets are the bundle's (or, from scratch, these).
DEMO_STAGE_STEPS = {"behavior": 1200, "universal": 1200}
FROM_SCRATCH_STAGE_STEPS = {"wm": 1000, "mapping": 1500, "distance": 1000}
# Prompts in no task table's wording, answered zero-shot by the universal policy: (prompt,
# the task whose ground-truth reward scores it). The VLM evaluation's fixed paraphrase of
# cheetah run (founder_gym.vlm.evaluate.PARAPHRASES), not a wording of the demo's own.
DEMO_UNIVERSAL_PROMPTS: tuple[tuple[str, str], ...] = ((PARAPHRASES["cheetah-run"], "cheetah-run"),)
DEMO_PARTS = (
    Part("random", "cheetah-stand", 3000),
    Part("explore", "cheetah-stand", 3000),
    Part("expert", "cheetah-stand", 7000),
    Part("expert", "cheetah-run", 7000),
)


@dataclass(frozen=True)
class DemoConfig:
    """Settings of the demo job (the defaults are the 40-minute CPU demo).

    Attributes:
        out_dir: dataset, FOUNDER run, agents, results and report all go under it.
        domain: the domain of every task.
        parts: what the dataset holds (policy, task, transitions).
        tasks: the tasks FOUNDER learns from their paper prompts (and is evaluated on).
        td3_tasks: the tasks the TD3 baseline learns (one agent each).
        preset: FOUNDER's preset (network sizes); ``stage_steps`` sets the budgets.
        stage_steps: gradient steps per FOUNDER stage (a bundle's stages keep its steps).
        pretrained: a pretraining bundle (:mod:`founder_gym.agents.pretrained`) installed
            instead of training the world model, mapping, distance and aligner; None: train
            them (``founder-gym demo --from-scratch``).
        td3_preset, td3_steps: the TD3 baseline's preset and gradient steps per task.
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
    td3_tasks: tuple[str, ...] = ("cheetah-stand", "cheetah-run")
    preset: str = "small"
    stage_steps: dict[str, int] = field(default_factory=lambda: dict(DEMO_STAGE_STEPS))
    pretrained: Path | None = SHIPPED_PRETRAINING
    td3_preset: str = "small"
    td3_steps: int = 200  # about 1.1 s per step on 2 cores (batch 256, DrQ encoder)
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
        extra = [t for t in self.td3_tasks if t not in self.tasks]
        if extra:
            raise ValueError(f"td3_tasks {extra} are not among the tasks {self.tasks}")
        from founder_gym.agents.pretrained import BUNDLE_FILE

        if self.pretrained is not None and not (Path(self.pretrained) / BUNDLE_FILE).is_file():
            raise FileNotFoundError(
                f"no pretraining bundle at {self.pretrained} ({BUNDLE_FILE} is missing); "
                "train from scratch (--from-scratch) or give another bundle"
            )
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


def _stage_steps(config: DemoConfig) -> dict[str, int]:
    """The budgets: ``config.stage_steps`` over the from-scratch pretraining budgets."""
    scratch = FROM_SCRATCH_STAGE_STEPS if config.pretrained is None else {}
    return {**scratch, **config.stage_steps}


def _founder(config: DemoConfig) -> Any:
    from founder_gym.agents import Founder

    return Founder(
        config.domain,
        vlm=config.vlm,
        vlm_kwargs=config.vlm_kwargs,
        preset=config.preset,
        run_dir=Path(config.out_dir) / "founder",
        seed=config.seed,
        stage_steps=_stage_steps(config),
    )


def _founder_agents(config: DemoConfig, data: Any, console: Console) -> dict[str, Path]:
    from founder_gym.tasks import get_task

    out = Path(config.out_dir)
    agents = {}
    agent = _founder(config)
    source = (
        f"the bundle {config.pretrained} installed"
        if config.pretrained is not None
        else f"from scratch, {_stage_steps(config)}"
    )
    console.print(f"[2/6] FOUNDER pretraining in {agent.run} ({source})")
    agent.pretrain(data, config.pretrained)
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
    if not config.universal_prompts:
        return None
    path = Path(config.out_dir) / "agents" / "founder-universal"
    if (path / "agent.json").is_file():
        console.print(f"[4/6] universal policy: reusing {path}")
        return path
    agent = _founder(config)
    console.print("[4/6] the universal policy (goals from the dataset, any prompt at rollout)")
    agent.pretrain(data, config.pretrained).learn_universal()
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


def _td3_agents(config: DemoConfig, data: Any, console: Console) -> dict[str, Path]:
    from founder_gym.baselines.td3 import OfflineTD3, preset
    from founder_gym.tasks import get_task

    agents = {}
    for task in config.td3_tasks:
        path = Path(config.out_dir) / "agents" / f"td3-{task}"
        agents[task] = path
        if (path / "td3.json").is_file():
            console.print(f"[5/6] TD3: reusing {path}")
            continue
        prompt = get_task(task).prompt
        console.print(f"[5/6] offline TD3 with VLM rewards for {prompt!r}")
        td3 = OfflineTD3(
            config.domain,
            vlm=config.vlm,
            vlm_kwargs=config.vlm_kwargs,
            config=preset(config.td3_preset, steps=config.td3_steps, seed=config.seed),
        )
        td3.learn(data, prompt, log_dir=path / "tb")
        td3.save(path)
    return agents


def _evaluate_all(
    config: DemoConfig,
    founder: dict[str, Path],
    td3: dict[str, Path],
    universal: Path | None,
    console: Console,
) -> list[Path]:
    from founder_gym.agents.kinds import load_agent
    from founder_gym.agents.random_agent import RandomPolicy
    from founder_gym.eval.evaluate import evaluate, write_evaluation
    from founder_gym.tasks import get_task

    out = Path(config.out_dir)
    jobs: list[tuple[Path, str]] = [(founder[t], t) for t in config.tasks]
    jobs += [(path, task) for task, path in td3.items()]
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
    return [*founder.values(), *td3.values(), *([universal] if universal else []), *randoms]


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
    td3 = _td3_agents(config, data, console)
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
