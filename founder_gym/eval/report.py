"""``founder-gym report``: one Markdown page for a FOUNDER run and the agents trained in it.

The page opens with every stage's health (its held-out diagnostic against a reference that
needs no learning, :mod:`founder_gym.eval.doctor`), then links what each stage left on disk
(configs, checkpoints, TensorBoard logs, open-loop videos, diagnostics, learning curves,
rollout GIFs) and shows the figures a person wants first (world-model errors, grounding
diagnostics, final behaviour metrics, evaluation scores), and, for each text prompt an
agent was evaluated with, the prompt's goal as a picture (:mod:`founder_gym.eval.ground`).
Pictures it draws are written to ``RUN/report/``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from founder_gym.agents.kinds import method_of
from founder_gym.common.health import format_health
from founder_gym.common.run_layout import RunLayout, WorldModelRun
from founder_gym.common.training_loop import METRICS_FILE
from founder_gym.eval.doctor import run_health
from founder_gym.eval.plots import plot_curves

CURVE_KEYS = ("reward", "return", "entropy")
BEHAVIOR_KEYS = ("reward", "return", "entropy", "steps_per_s")


def _read_json(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _link(target: Path, base: Path) -> str:
    return os.path.relpath(target, base)


def _number(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _table(header: list[str], rows: list[list[Any]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_number(v) for v in row) + " |" for row in rows]
    return [*lines, ""]


def _step(stage: Path) -> int | None:
    state = _read_json(stage / "checkpoint" / "state.json")
    return None if state is None else int(state["step"])


def _world_model(wm: Path, base: Path) -> list[str]:
    lines = ["## World model", ""]
    config = _read_json(wm / "config.json")
    if config is None:
        return [*lines, "Not trained yet.", ""]
    model, train = config["model"], config["train"]
    lines += _table(
        ["trained steps", "of", "deter", "stoch", "image", "batch", "dataset"],
        [
            [
                _step(wm),
                train["steps"],
                model["deter"],
                f"{model['stoch']}x{model['classes']}",
                model["image_size"],
                f"{train['batch_size']}x{train['seq_len']}",
                config["dataset"]["root"],
            ]
        ],
    )
    quality = _read_json(wm / "eval.json")
    if quality:
        rows = [[k, v] for k, v in quality.items() if isinstance(v, int | float)]
        lines += ["Held-out quality (MSE per pixel):", "", *_table(["measure", "value"], rows)]
    videos = sorted(
        (wm / "videos").glob("openloop_*.gif"), key=lambda p: int(p.stem.split("_")[-1])
    )
    if videos:
        lines += [
            f"Open-loop prediction at step {int(videos[-1].stem.split('_')[-1])} "
            "(top: true frames, bottom: model; 5 observed, then imagined):",
            "",
            f"![open loop]({_link(videos[-1], base)})",
            "",
        ]
    lines += [
        f"Config: [{_link(wm / 'config.json', base)}]({_link(wm / 'config.json', base)}), "
        f"TensorBoard: `tensorboard --logdir {wm / 'tb'}`",
        "",
    ]
    return lines


def _grounding(wm: Path, base: Path) -> list[str]:
    lines = ["## Grounding (mapping, distance, baselines' modules)", ""]
    stages = sorted(p for p in WorldModelRun(wm).grounding.glob("*") if p.is_dir())
    if not stages:
        return [*lines, "Not trained yet.", ""]
    for stage in stages:
        diagnostic = _read_json(stage / "diagnostic.json") or {}
        config = (_read_json(stage / "config.json") or {}).get("config", {})
        lines += [f"### {stage.name}", ""]
        lines += [f"Trained {_step(stage)} of {config.get('steps', '?')} steps.", ""]
        scalars = [[k, v] for k, v in diagnostic.items() if isinstance(v, int | float)]
        if scalars:
            lines += _table(["held-out diagnostic", "value"], scalars)
    return lines


def _behaviour(run: Path, base: Path, pictures: Path) -> list[str]:
    lines = ["## Behaviour (one policy per reward, prompt and seed; universal ones too)", ""]
    layout = RunLayout(run)
    folders = [*layout.behaviors.glob("*"), *layout.universals.glob("*")]
    runs = sorted(p for p in folders if (p / METRICS_FILE).is_file())
    if not runs:
        return [*lines, "No policy learned yet.", ""]
    rows = []
    for policy in runs:
        meta = _read_json(policy / "config.json") or {}
        metrics = (policy / METRICS_FILE).read_text().splitlines()
        last = json.loads(metrics[-1]) if metrics else {}
        rows.append(
            [
                policy.name,
                meta.get("reward", "?"),
                repr(meta.get("prompt", "?")),
                f"{_step(policy) or 0}/{meta.get('config', {}).get('steps', '?')}",
                *[last.get(k, float("nan")) for k in BEHAVIOR_KEYS],
            ]
        )
    lines += _table(["policy", "reward", "prompt", "steps", *BEHAVIOR_KEYS], rows)
    curves = plot_curves(
        {p.name: p / METRICS_FILE for p in runs},
        CURVE_KEYS,
        pictures / "behavior_curves.png",
        title="behaviour learning in imagination (pseudo-reward)",
    )
    return [*lines, f"![behaviour curves]({_link(curves, base)})", ""]


def _agents(agents: list[Path], base: Path) -> list[str]:
    lines = ["## Agents and evaluations (ground-truth task reward)", ""]
    rows, videos = [], []
    for agent in agents:
        method = method_of(agent)
        for path in sorted((agent / "eval").glob("*.json")):
            result = json.loads(path.read_text())
            rows.append(
                [
                    _link(agent, base),
                    method,
                    result["env_id"],
                    len(result["returns"]),
                    result["mean_return"],
                    result["mean_normalized"],
                    "-" if result.get("success_rate") is None else result["success_rate"],
                ]
            )
            if result.get("video"):
                videos.append((agent.name, result["env_id"], Path(result["video"])))
            if path.with_suffix(".png").is_file():
                videos.append(
                    (
                        agent.name,
                        f"{result['env_id']} (real vs pseudo return)",
                        path.with_suffix(".png"),
                    )
                )
    if not rows:
        return [*lines, "No evaluated agent given.", ""]
    lines += _table(
        ["agent", "method", "task", "episodes", "return", "normalized", "success"], rows
    )
    for name, env_id, video in videos:
        if video.is_file():
            lines += [f"{name} on {env_id}:", "", f"![rollout]({_link(video, base)})", ""]
    return lines


def _evaluated_prompts(agent: Path) -> list[str]:
    """The text prompts a FOUNDER agent acted on in its evaluations: its own (per-prompt)
    or each episode's (universal; an episode told nothing had its task's prompt)."""
    from founder_gym.tasks import get_task

    meta = _read_json(agent / "agent.json") or {}
    if not meta.get("universal"):
        prompt = meta.get("prompt")
        return [prompt] if isinstance(prompt, str) and prompt != "<video>" else []
    prompts: list[str] = []
    for path in sorted((agent / "eval").glob("*.json")):
        result = json.loads(path.read_text())
        for told in result.get("prompt") or [None]:
            text = get_task(result["env_id"]).prompt if told is None else told
            if text != "<video>" and text not in prompts:
                prompts.append(text)
    return prompts


def _goals(run: Path, agents: list[Path], base: Path, pictures: Path, vlm: Any) -> list[str]:
    """Each evaluated text prompt's goal picture, drawn with ``vlm`` (default: the VLM its
    agent recorded)."""
    from founder_gym.agents.prompt_goals import prompt_key
    from founder_gym.eval.ground import ground_picture

    lines = ["## Goals of the evaluated prompts", ""]
    lines += [
        "Per prompt: the goal state z_g decoded, each ensemble head's goal decoded, and the "
        "dataset frames nearest to z_g by the temporal distance D.",
        "",
    ]
    drawn = 0
    seen: set[tuple[str, str]] = set()  # a prompt shared by many agents is drawn once
    for agent in agents:
        recorded = ((_read_json(agent / "agent.json") or {}).get("vlm") or {}).get("name")
        for prompt in _evaluated_prompts(agent):
            key = (prompt, str(vlm if vlm is not None else recorded))
            if key in seen:
                continue
            seen.add(key)
            out = pictures / f"goal-{prompt_key(prompt)}.png"
            try:
                ground_picture(run, prompt, out, vlm=vlm if vlm is not None else recorded)
            except (FileNotFoundError, ValueError) as error:
                lines += [f"{prompt!r}: no picture ({error})", ""]
                continue
            lines += [f"{prompt!r}:", "", f"![goal]({_link(out, base)})", ""]
            drawn += 1
    return lines if drawn or len(lines) > 4 else []


def write_report(
    run: str | Path,
    agents: list[str | Path] | None = None,
    out: str | Path | None = None,
    vlm: Any = None,
) -> Path:
    """Write the Markdown report of FOUNDER run ``run`` (default ``RUN/report.md``).

    Args:
        run: a FOUNDER run directory (holds ``founder.json`` and ``wm/``).
        agents: saved agent directories whose evaluations to list.
        out: the Markdown file.
        vlm: the VLM that grounds the goal pictures (name or object; default the one each
            agent recorded).

    Raises:
        FileNotFoundError: ``run`` is not a FOUNDER run directory.
    """
    run = Path(run)
    layout = RunLayout(run)
    meta = _read_json(layout.meta)
    if meta is None:
        raise FileNotFoundError(f"{run} is not a FOUNDER run directory (no founder.json)")
    out = Path(out) if out is not None else layout.report
    base = out.parent
    pictures = layout.report_pictures
    lines = [f"# FOUNDER run `{run}`", ""]
    lines += ["## Health", "", format_health(run_health(run), markdown=True), "", "## Run", ""]
    lines += _table(["field", "value"], [[k, v] for k, v in meta.items()])
    lines += _world_model(layout.wm.root, base)
    lines += _grounding(layout.wm.root, base)
    lines += _behaviour(run, base, pictures)
    lines += _agents([Path(a) for a in agents or []], base)
    lines += _goals(run, [Path(a) for a in agents or []], base, pictures, vlm)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines))
    return out
