"""Restoring a study's committed results into a lost study folder
(``founder-gym study DOMAIN --restore``).

A study longer than a session lives in ``runs/study/{domain}``, which a fresh machine does
not have. Its committed results (``results/{domain}/``, :mod:`.results`) hold each
evaluated agent's evaluations and its small metadata file (``agent.json``, ``td3.json``,
...), never its weights. :func:`restore_results` copies those back as agent folders
without weights, so that the study keeps those agents' jobs done and runs only the rest:

- only into a study of the same config (:data:`RUN_ONLY` fields aside; a study may add
  prompt sets, :data:`ADDITIVE_FIELDS`, whose video jobs are new) on a dataset of the
  same content (:meth:`~founder_gym.data.dataset.OfflineDataset.content_digest`): the
  agents trained after the restore learn from a world model trained again from the same
  episodes, config and seed;
- never an agent whose job runs alone (each method's first agent, HILP's first): those
  train the shared stages that the other jobs wait for, so they run again; their new
  scores beside the committed ones measure how well a study reproduces;
- a model-based agent only with its task's committed reward-consistency table, which
  tests the agents' behaviours in the shared run (a task without one is trained again);
- until the jobs of the agents of those two kinds have run again, their committed files
  wait in ``ROOT/committed/`` (no job sees them), and the results written meanwhile still
  hold them (``study.json``'s ``carried``), so that running only some jobs (``--only``) or
  reporting between sessions loses none of the committed agents;
- never over a folder that exists: what is on disk wins.

Each restored folder holds ``restored.json`` (where from, the results' commit). Loading a
restored agent fails on its missing weights; its evaluations are what the study compares.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from founder_gym.study.config import StudyConfig
from founder_gym.study.plan import Job, StudyLayout, plan_study
from founder_gym.study.runner import JOBS_LOG, log_name

RESTORED_FILE = "restored.json"
# ROOT/COMMITTED_PRECISIONS: the committed training precisions of the restored and carried
# jobs (by log name; their logs are not restored)
COMMITTED_PRECISIONS = "committed_precisions.json"


class RestoreError(ValueError):
    """Committed results that cannot be restored into this study (named in the message)."""


# StudyConfig fields that change how a study runs, not what it computes
RUN_ONLY = ("jobs", "workers")
# StudyConfig fields whose values only add jobs: the committed ones must be among this
# study's (a study restored with more prompt sets runs their video jobs, nothing else anew)
ADDITIVE_FIELDS = ("prompt_sets",)
# StudyConfig fields added after results were committed, with the value those studies ran
# with (a committed config without the field ran with it)
LATER_FIELDS: dict[str, Any] = {"iql_steps": 0}


@dataclass
class RestoreSummary:
    """What :func:`restore_results` did: the agent folders ``restored``, the committed
    agents ``skipped`` (name -> why), those of them ``carried`` into the results until
    their jobs run again, and the reward-consistency tables restored."""

    restored: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    carried: list[str] = field(default_factory=list)
    reward_eval: list[str] = field(default_factory=list)


def agent_marker(folder: Path) -> str | None:
    """The metadata file (``agent.json``, ``td3.json``, ...) of agent folder ``folder``."""
    from founder_gym.agents.kinds import AGENT_KINDS, agent_kind

    try:
        return AGENT_KINDS[agent_kind(folder)].marker
    except FileNotFoundError:
        return None


def agent_vlm(folder: Path) -> str | None:
    """The identity of the VLM that agent folder ``folder`` was made with (from its metadata
    file; None for an agent without one, such as the random policy)."""
    marker = agent_marker(folder)
    if marker is None:
        return None
    vlm = json.loads((folder / marker).read_text()).get("vlm")
    return vlm.get("identity") if isinstance(vlm, dict) else vlm


def study_vlm(config: StudyConfig) -> str:
    """The identity of the VLM the study's jobs use (``--model``, default the shipped one)."""
    from founder_gym.vlm.mini import mini_identity

    return mini_identity(config.vlm_weights)


def _check_same_study(config: StudyConfig, committed: dict[str, Any], where: Path) -> None:
    as_json = json.loads(json.dumps(config.to_json()))  # tuples as the lists committed
    ours = {k: v for k, v in as_json.items() if k not in RUN_ONLY}
    committed_config = {**LATER_FIELDS, **committed.get("config", {})}
    theirs = {k: v for k, v in committed_config.items() if k not in RUN_ONLY}

    def same(key: str) -> bool:
        if key in ADDITIVE_FIELDS:
            return set(theirs.get(key) or ()) <= set(ours.get(key) or ())
        return ours.get(key) == theirs.get(key)

    differ = sorted(k for k in set(ours) | set(theirs) if not same(k))
    if differ:
        shown = {k: (theirs.get(k), ours.get(k)) for k in differ}
        raise RestoreError(
            f"{where} is another study's results: config fields {differ} differ "
            f"(committed, this study): {shown}"
        )


def _check_same_data(config: StudyConfig, committed: dict[str, Any], where: Path) -> None:
    from founder_gym.data.dataset import OfflineDataset
    from founder_gym.data.storage import DatasetError

    recorded = committed.get("dataset_digest")
    if recorded is None:
        raise RestoreError(
            f"{where} records no dataset digest (written before results carried one), so "
            "its agents cannot be matched to a dataset; run the study without --restore"
        )
    try:
        found = OfflineDataset(config.dataset_dir).content_digest()
    except (DatasetError, OSError) as error:
        raise RestoreError(
            f"the study's dataset must be on disk to match the results of {where} to it "
            f"(collect it first: founder-gym collect {config.domain} --recipe "
            f"{config.recipe_name} --out {config.dataset_dir}): {error}"
        ) from error
    if found != recorded:
        raise RestoreError(
            f"{config.dataset_dir} is not the dataset of {where}: its content digest is "
            f"{found}, the results' {recorded} (another recipe, seed or collection; "
            f"{_collected_with(config.dataset_dir)})"
        )


def _collected_with(dataset: Path) -> str:
    """The worker counts that ``dataset``'s collect runs used, as a hint (a recipe's parts
    are cut into one piece per worker, so another count collects other episodes)."""
    from founder_gym.data.collect import COLLECT_LOG

    log = Path(dataset) / COLLECT_LOG
    lines = log.read_text().splitlines() if log.is_file() else []
    workers = sorted({json.loads(line).get("workers") for line in lines if line.strip()} - {None})
    if not workers:
        return "its collect runs are not recorded"
    return (
        f"it was collected with --workers {', '.join(map(str, workers))}: the episodes depend "
        "on the worker count, so recollect with the committed dataset's count"
    )


def _solo_agents(config: StudyConfig, layout: StudyLayout) -> set[str]:
    """Agent folder names whose learn job runs alone (trains shared stages)."""
    return {Path(j.argv[-1]).name for j in plan_study(config, layout) if j.solo and j.done}


def restore_results(
    config: StudyConfig, layout: StudyLayout, results: str | Path
) -> RestoreSummary:
    """Copy the committed agents of ``results`` (``results/{domain}``) into ``layout`` (see
    the module doc); returns what was restored and what was not, and why.

    Raises:
        RestoreError: ``results`` holds no ``study.json``, or its results are another
            config's, or of a dataset of other content.
    """
    results = Path(results)
    study_file = results / "study.json"
    if not study_file.is_file():
        raise RestoreError(f"no committed study to restore: {study_file} does not exist")
    committed = json.loads(study_file.read_text())
    _check_same_study(config, committed, results)
    _check_same_data(config, committed, results)
    summary = RestoreSummary()
    tables = results / "reward_eval"
    model_based = set(config.methods) if config.reward_eval else set()
    solo = _solo_agents(config, layout)
    vlm = study_vlm(config)
    evals = results / "evals"
    for folder in sorted(evals.iterdir()) if evals.is_dir() else ():
        marker = agent_marker(folder)
        why, carry = _why_not(folder, marker, layout, solo, model_based, tables, vlm)
        source = {"from": str(results), "commit": committed.get("commit")}
        if carry and _copy_agent(folder, str(marker), layout.committed, source):
            summary.carried.append(folder.name)
        if why:
            summary.skipped[folder.name] = why
            continue
        _copy_agent(folder, str(marker), layout.agents, source)
        summary.restored.append(folder.name)
    for task in config.task_names if model_based else ():
        for suffix in (".json", ".md"):
            source = tables / f"{task}{suffix}"
            target = layout.run / "reward_eval" / source.name
            if source.is_file() and not target.exists():
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(source, target)
                if suffix == ".json":
                    summary.reward_eval.append(task)
    kept = layout.committed.iterdir() if layout.committed.is_dir() else ()
    _carry_job_records(config, layout, committed, {p.name for p in kept})
    return summary


SOLO_REASON = "its job trains shared stages alone: it runs again"


def _copy_agent(folder: Path, marker: str, into: Path, source: dict[str, Any]) -> bool:
    """Copy committed agent ``folder``'s metadata file and evaluations to ``into/NAME``
    (whole or not at all); False where that folder exists (what is on disk wins)."""
    target = into / folder.name
    if target.exists():
        return False
    staging = into / f".{folder.name}.restoring"
    shutil.rmtree(staging, ignore_errors=True)
    (staging / "eval").mkdir(parents=True)
    shutil.copy2(folder / marker, staging / marker)
    for path in sorted(folder.glob("*-v0-seed*.json")):
        shutil.copy2(path, staging / "eval" / path.name)
    (staging / RESTORED_FILE).write_text(json.dumps(source, indent=1))
    staging.replace(target)
    return True


def _why_not(
    folder: Path,
    marker: str | None,
    layout: StudyLayout,
    solo: set[str],
    model_based: set[str],
    tables: Path,
    vlm: str,
) -> tuple[str | None, bool]:
    """Why the committed agent ``folder`` is not restored (None: it is), and whether its
    committed files are carried in the results until its job runs again (the study's own
    config and VLM would make it again); ``vlm`` is the study's VLM identity."""
    if marker is None:
        return "no agent metadata committed (results written before they carried it)", False
    if (layout.agents / folder.name).exists():
        return "already in the study folder", False
    made_with = agent_vlm(folder)
    if made_with not in (None, vlm):
        return f"made with VLM {made_with}, the study's is {vlm}: it runs again", False
    if folder.name in solo:
        return SOLO_REASON, True
    meta = json.loads((folder / marker).read_text())
    if marker == "agent.json" and meta.get("reward") in model_based and not meta.get("universal"):
        tasks = [p.name.split("-v0-seed")[0] for p in folder.glob("*-v0-seed*.json")]
        missing = [t for t in tasks if not (tables / f"{t}.json").is_file()]
        if missing:
            why = f"no committed reward-consistency table of {missing}: its behaviour is needed"
            return why + ", it runs again", True
    return None, False


def _job_agent(job: Job, layout: StudyLayout) -> str | None:
    """The agent folder name that ``job`` trains or evaluates (None: no agent's job)."""
    for path in job.done:
        try:
            return path.relative_to(layout.agents).parts[0]
        except ValueError:
            continue
    return None


def _carry_job_records(
    config: StudyConfig, layout: StudyLayout, committed: dict, carried: set[str]
) -> None:
    """Keep the committed records of every job that the restore made done (status
    ``restored``) or whose agent waits in ``ROOT/committed`` (``carried``; status
    ``carried``, until the job runs again): their seconds go to the jobs log, so that the
    study's wall times still count them, and their training precisions to
    :data:`COMMITTED_PRECISIONS`, which the results merge under those of the jobs' logs."""
    log = layout.root / JOBS_LOG
    seen = set()
    if log.is_file():
        seen = {json.loads(line)["job"] for line in log.read_text().splitlines() if line}
    seconds = committed.get("wall_seconds", {}).get("jobs", {})
    precisions = committed.get("precisions", {})
    lines, kept = [], {}
    for job in plan_study(config, layout):
        status = (
            "restored"
            if job.is_done()
            else "carried"
            if _job_agent(job, layout) in carried
            else None
        )
        if status is None:
            continue
        if job.name in seconds and job.name not in seen:
            lines.append(
                json.dumps({"job": job.name, "status": status, "seconds": seconds[job.name]})
            )
        stem = Path(log_name(job)).stem
        if stem in precisions:
            kept[stem] = precisions[stem]
    layout.root.mkdir(parents=True, exist_ok=True)
    if lines:
        with log.open("a") as out:
            out.write("\n".join(lines) + "\n")
    if kept:
        target = layout.root / COMMITTED_PRECISIONS
        known = json.loads(target.read_text()) if target.is_file() else {}
        staging = target.with_name(target.name + ".tmp")
        staging.write_text(json.dumps({**kept, **known}, indent=1, sort_keys=True))
        staging.replace(target)


def describe(summary: RestoreSummary) -> str:
    """One line on what a restore did."""
    why: dict[str, int] = {}
    for reason in summary.skipped.values():
        why[reason] = why.get(reason, 0) + 1
    left = "; ".join(f"{n} not restored: {r}" for r, n in sorted(why.items()))
    carried = f"; {len(summary.carried)} kept in the results until then" if summary.carried else ""
    return (
        f"restored {len(summary.restored)} agents and {len(summary.reward_eval)} "
        f"reward-consistency tables" + (f"; {left}" if left else "") + carried
    )
