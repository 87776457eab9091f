"""A study's committed results: small files only, never weights or datasets.

``results/{domain}/`` gets::

    comparison.md / .json / .png     every method's normalized score per task (mean, std
                                     over seeds), the `founder-gym compare` table
    reward_eval/{task}.md / .json    the reward-consistency table (the paper's Table 3)
    video_prompts.md / .json         each prompt-set video's policies on the tasks it targets
    evals/{agent}/{task}-v0-seed0.json   each agent's evaluation (less its per-step rewards)
    evals/{agent}/agent.json (td3.json, ...)   its metadata (method, configs; no weights),
                                     which ``study --restore`` copies back (:mod:`.restore`)
    goals/goal-{prompt}.png / .json  each prompt's goal picture from the study's report
                                     (z_g decoded, its heads, the nearest dataset frames)
    study.json                       the command, commit, config, machine, wall times,
                                     the dataset's content digest, the restored agents
                                     (and those carried until their jobs run again),
                                     each job's training precisions (from its log)

:func:`update_readme` rewrites the README's result tables from those files.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

from founder_gym.common.precision import cpu_model
from founder_gym.study.config import StudyConfig
from founder_gym.study.plan import StudyLayout, plan_study, video_prompts
from founder_gym.study.restore import (
    COMMITTED_PRECISIONS,
    RESTORED_FILE,
    agent_marker,
    agent_vlm,
)
from founder_gym.study.runner import JOBS_LOG, RunSummary

README_BEGIN = "<!-- study:{domain} -->"
README_END = "<!-- /study:{domain} -->"
RESULTS_HEADING = "## Results"
CROSS_DOMAIN = "cross-domain"  # the README block and results/ files of every video table


def _commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def _wall_times(root: Path) -> dict[str, float]:
    """Seconds of each job that ran, over every run of the study (the last one counts), and
    of each job restored or carried from committed results (their committed seconds, until
    a carried job runs again)."""
    times: dict[str, float] = {}
    log = root / JOBS_LOG
    if log.is_file():
        for line in log.read_text().splitlines():
            entry = json.loads(line)
            if entry["status"] in ("ran", "restored", "carried"):
                times[entry["job"]] = entry["seconds"]
    return times


def _precisions(root: Path) -> dict[str, list[str]]:
    """Per job that logged one: the precisions its stages trained in (each trained stage
    prints ``...: precision bf16 (probe 2x fp32), ...`` at start; the machine chooses).
    Restored and carried jobs keep their committed ones, unless their own log says."""
    import re

    pattern = re.compile(r": precision (fp32|bf16)\b")
    committed = root / COMMITTED_PRECISIONS
    found: dict[str, list[str]] = json.loads(committed.read_text()) if committed.is_file() else {}
    for log in sorted((root / "logs").glob("*.log")):
        text = log.read_text(errors="replace")
        used = sorted(set(pattern.findall(text.replace("\r", "\n"))))
        if used:
            found[log.stem] = used
    return dict(sorted(found.items()))


def _compact(path: Path) -> dict[str, Any]:
    """An evaluation without its per-step rewards (about 95% of the file; the episode
    returns stay), which stay in the study folder at ``per_step_rewards``."""
    record = json.loads(path.read_text())
    if record.pop("rewards", None) is not None:
        record["per_step_rewards"] = str(path)
    return record


def _digest(config: StudyConfig) -> dict[str, Any] | None:
    """The study dataset's content digest (None when it is not on disk)."""
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.data.storage import DatasetError

    try:
        return OfflineDataset(config.dataset_dir).content_digest()
    except (DatasetError, OSError):
        return None


def _copy_goals(layout: StudyLayout, out: Path) -> list[str]:
    """Copy the report's goal pictures (and their records) to ``out``; returns the PNGs'
    names (none before the study's report job has run)."""
    from founder_gym.common.run_layout import RunLayout

    pictures = sorted(RunLayout(layout.run).report_pictures.glob("goal-*.png"))
    shutil.rmtree(out, ignore_errors=True)
    for picture in pictures:
        out.mkdir(parents=True, exist_ok=True)
        for source in (picture, picture.with_suffix(".json")):
            if source.is_file():
                shutil.copy2(source, out / source.name)
    return [p.name for p in pictures]


def study_agents(layout: StudyLayout) -> tuple[list[Path], list[Path]]:
    """The evaluated agent folders whose results a study writes, by name, and those of them
    carried from its committed results (``ROOT/committed``, :mod:`.restore`) because their
    jobs have not run again yet; an agent of the study's own wins over a carried one."""
    found = layout.agents.iterdir() if layout.agents.is_dir() else ()
    own = {p.name: p for p in found if (p / "eval").is_dir()}
    kept = layout.committed.iterdir() if layout.committed.is_dir() else ()
    carried = {p.name: p for p in kept if (p / "eval").is_dir() and p.name not in own}
    agents = {**own, **carried}
    return [agents[n] for n in sorted(agents)], [carried[n] for n in sorted(carried)]


class ResultsOverwriteError(ValueError):
    """Committed results that writing a study's results would drop (named in the message)."""


def check_keeps_results(layout: StudyLayout, out: str | Path) -> None:
    """Refuse a study folder that holds none of the agents committed in ``out``: writing its
    results there would drop every committed agent (a lost study folder, run again without
    ``--restore``).

    Raises:
        ResultsOverwriteError: naming the folders and the two ways on.
    """
    evals = Path(out) / "evals"
    committed = sorted(p.name for p in evals.iterdir() if p.is_dir()) if evals.is_dir() else []
    if not committed:
        return
    ours = {p.name for p in study_agents(layout)[0]}
    if ours & set(committed):
        return
    raise ResultsOverwriteError(
        f"{out} holds {len(committed)} committed agents (e.g. {committed[0]}) and "
        f"{layout.root} none of them: writing the results there would drop them. Run with "
        "--restore to copy them back first (same config and dataset content), or give "
        "--out another folder"
    )


def write_results(
    config: StudyConfig, layout: StudyLayout, out: str | Path, command: str, summary: RunSummary
) -> Path:
    """Write the study's result files to ``out`` (see the module doc); returns ``out``."""
    from founder_gym.eval.compare import comparison, to_markdown
    from founder_gym.eval.plots import plot_comparison

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    agents, carried = study_agents(layout)
    evals_dir = out / "evals"
    shutil.rmtree(evals_dir, ignore_errors=True)
    for agent in agents:
        for path in sorted((agent / "eval").glob("*.json")):
            (evals_dir / agent.name).mkdir(parents=True, exist_ok=True)
            (evals_dir / agent.name / path.name).write_text(json.dumps(_compact(path)) + "\n")
        marker = agent_marker(agent)  # its method and config (small), for --restore
        if marker and (evals_dir / agent.name).is_dir():
            shutil.copy2(agent / marker, evals_dir / agent.name / marker)
    result = comparison(agents, list(config.task_names))
    (out / "comparison.md").write_text(to_markdown(result) + "\n")
    (out / "comparison.json").write_text(json.dumps(result, indent=2) + "\n")
    plot_comparison(result, out / "comparison.png")
    reward_dir = layout.run / "reward_eval"
    copied = []
    for task in config.task_names:
        for suffix in (".md", ".json"):
            source = reward_dir / f"{task}{suffix}"
            if source.is_file():
                (out / "reward_eval").mkdir(exist_ok=True)
                shutil.copy2(source, out / "reward_eval" / source.name)
                copied.append(source.name)
    goals = _copy_goals(layout, out / "goals")
    videos = video_table(config, layout)
    if videos["rows"]:
        (out / "video_prompts.json").write_text(json.dumps(videos, indent=2) + "\n")
        (out / "video_prompts.md").write_text(video_markdown(videos) + "\n")
    times = _wall_times(layout.root)
    # jobs not yet tried (done files missing; failed and blocked ones are listed apart): a
    # study that spans sessions is reported partial
    tried = set(summary.failed) | set(summary.blocked)
    pending = [
        j.name
        for j in plan_study(config, layout)
        if j.done and not j.is_done() and j.name not in tried
    ]
    record: dict[str, Any] = {
        "command": command,
        "commit": _commit(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "cpu": cpu_model(),
        "config": config.to_json(),
        "dataset": str(config.dataset_dir),
        "dataset_digest": _digest(config),
        "agents": [a.name for a in agents],
        "vlms": _vlms(agents),
        "restored": [a.name for a in agents if a not in carried and (a / RESTORED_FILE).is_file()],
        "carried": [a.name for a in carried],
        "reward_eval": copied,
        "goals": goals,
        "wall_seconds": {"total": round(sum(times.values()), 1), "jobs": times},
        "precisions": _precisions(layout.root),
        "incomplete": {
            "failed": sorted(summary.failed),
            "blocked": sorted(summary.blocked),
            "pending": pending,
        },
    }
    (out / "study.json").write_text(json.dumps(record, indent=2) + "\n")
    return out


def video_table(config: StudyConfig, layout: StudyLayout) -> dict[str, Any]:
    """Rows (video, target task) x columns (video methods) of the mean +- std over seeds of
    the normalized score of the policies prompted with the video."""
    import numpy as np

    from founder_gym.methods import METHODS

    titles = [METHODS[m].title for m in config.video_methods]
    rows = []
    for video in video_prompts(config):
        for task in video.targets:
            cells: dict[str, Any] = {}
            for method, title in zip(config.video_methods, titles, strict=True):
                scores = []
                for seed in config.seeds:
                    path = layout.video_agent(method, video.name, seed) / "eval"
                    path = path / f"{task}-v0-seed0.json"
                    if path.is_file():
                        scores.append(json.loads(path.read_text())["mean_normalized"])
                cells[title] = (
                    {
                        "mean": float(np.mean(scores)),
                        "std": float(np.std(scores)),
                        "seeds": len(scores),
                    }
                    if scores
                    else None
                )
            rows.append(
                {
                    "video": video.name,
                    "kind": video.kind,
                    "source": video.source_task,
                    "target": task,
                    "cells": cells,
                }
            )
    return {"methods": titles, "rows": rows}


def video_markdown(table: dict[str, Any]) -> str:
    """:func:`video_table` as a Markdown table."""
    methods = table["methods"]
    lines = [
        "| prompt set | video (source task) | target task | " + " | ".join(methods) + " |",
        "|---|---|---|" + "---:|" * len(methods),
    ]
    for row in table["rows"]:
        cells = [
            "-" if c is None else f"{c['mean']:.2f} +- {c['std']:.2f} ({c['seeds']})"
            for c in (row["cells"].get(m) for m in methods)
        ]
        lines.append(
            f"| {row['kind']} | {row['video']} | {row['target']} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines)


def _vlms(agents: list[Path]) -> list[str]:
    """The identities of the VLMs that ``agents`` were made with, sorted."""
    return sorted({v for v in map(agent_vlm, agents) if v is not None})


def readme_block(domain: str, results: Path) -> str:
    """The README block of ``domain``: its comparison table and where it came from."""
    study = json.loads((results / "study.json").read_text())
    table = (results / "comparison.md").read_text().strip()
    minutes = study["wall_seconds"]["total"] / 60
    evals = results / "evals"
    vlms = study.get("vlms")  # older records: read from the committed agents
    if vlms is None:
        vlms = _vlms(sorted(evals.iterdir()) if evals.is_dir() else [])
    vlm = f", VLM {', '.join(f'`{v}`' for v in vlms)}" if vlms else ""
    commit = (study.get("commit") or "unknown")[:10]
    pending = study.get("incomplete", {}).get("pending", [])
    partial = (
        f" **Partial: {len(pending)} job{'s' if len(pending) != 1 else ''} still to run**"
        " (listed in `study.json`)."
        if pending
        else ""
    )
    lines = [
        README_BEGIN.format(domain=domain),
        f"**{domain}** (normalized score, mean +- std over seeds; `{results}/comparison.json`,"
        f" made by `{study['command']}` at commit {commit}{vlm}, {minutes:.0f} min of jobs"
        f" on {study['cpu']}).{partial}",
        "",
        table,
        README_END.format(domain=domain),
    ]
    return "\n".join(lines)


def cross_domain_table(results_root: str | Path) -> dict[str, Any] | None:
    """Every domain study's video-prompt rows (``results_root/*/video_prompts.json``) in one
    :func:`video_table`-shaped table (methods in first-seen order) with the ``domains`` it
    gathered, or None when no study prompted with videos."""
    methods: list[str] = []
    rows, domains = [], []
    for path in sorted(Path(results_root).glob("*/video_prompts.json")):
        table = json.loads(path.read_text())
        methods += [m for m in table["methods"] if m not in methods]
        rows += table["rows"]
        domains.append(path.parent.name)
    return {"methods": methods, "rows": rows, "domains": domains} if rows else None


def _put_block(text: str, name: str, block: str) -> str:
    """``text`` with the README block ``name`` replaced by ``block``, or ``block`` added at
    the end of the "Results" section (or of the text, under a new "Results" heading)."""
    begin, end = README_BEGIN.format(domain=name), README_END.format(domain=name)
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        return head + block + rest.split(end, 1)[1]
    if RESULTS_HEADING in text:
        head, rest = text.split(RESULTS_HEADING, 1)
        nxt = rest.find("\n## ")
        section, tail = (rest, "") if nxt < 0 else (rest[:nxt], rest[nxt:])
        return head + RESULTS_HEADING + section.rstrip("\n") + "\n\n" + block + "\n" + tail
    return text.rstrip("\n") + f"\n\n{RESULTS_HEADING}\n\n{block}\n"


def update_readme(readme: str | Path, results_root: str | Path = "results") -> list[str]:
    """Rewrite each domain's block in ``readme`` from ``results_root/{domain}/`` (a domain
    without a block gets one at the end of its "Results" section), and the cross-domain
    video table from every domain's (also written to ``results_root/cross-domain.md`` and
    ``.json``); returns the domains."""
    readme, results_root = Path(readme), Path(results_root)
    text = readme.read_text()
    domains = sorted(p.parent.name for p in results_root.glob("*/study.json"))
    for domain in domains:
        text = _put_block(text, domain, readme_block(domain, results_root / domain))
    cross = cross_domain_table(results_root)
    if cross is not None:
        table = video_markdown(cross)
        (results_root / f"{CROSS_DOMAIN}.json").write_text(json.dumps(cross, indent=2) + "\n")
        (results_root / f"{CROSS_DOMAIN}.md").write_text(table + "\n")
        sources = ", ".join(f"`{d}`" for d in cross["domains"])
        block = "\n".join(
            [
                README_BEGIN.format(domain=CROSS_DOMAIN),
                "**Cross-domain video prompts** (normalized score of the policies prompted with"
                " each video, mean +- std (seeds); `results/cross-domain.json`, gathered from"
                f" the studies of {sources}).",
                "",
                table,
                README_END.format(domain=CROSS_DOMAIN),
            ]
        )
        text = _put_block(text, CROSS_DOMAIN, block)
    tmp = readme.with_name(f".{readme.name}.tmp")
    tmp.write_text(text)
    tmp.replace(readme)
    return domains
