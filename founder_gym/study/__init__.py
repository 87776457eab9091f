"""One study per domain: the paper's comparison at a budget that fits the machine.

- :mod:`.config`: what a study runs (:class:`~.config.StudyConfig`, presets);
- :mod:`.plan`: the study as ``founder-gym`` jobs with their waits and done files;
- :mod:`.runner`: running the jobs, side by side where they may, resumably;
- :mod:`.results`: the committed result files and the README's tables;
- :mod:`.restore`: those files copied back into a study folder that was lost.

``founder-gym study DOMAIN`` runs :func:`run_study`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from founder_gym.study.config import StudyConfig
from founder_gym.study.plan import StudyLayout, plan_study, select_jobs
from founder_gym.study.restore import describe, restore_results
from founder_gym.study.results import check_keeps_results, write_results
from founder_gym.study.runner import RunSummary, run_jobs


def run_study(
    config: StudyConfig,
    root: str | Path | None = None,
    out: str | Path | None = None,
    command: str = "",
    progress: bool = True,
    run: bool = True,
    restore: bool = False,
    say: Callable[[str], None] = print,
    only: tuple[str, ...] = (),
) -> tuple[RunSummary, Path]:
    """Run (or continue) ``config``'s study in ``root`` (default ``runs/study/{domain}``) and
    write its results to ``out`` (default ``results/{domain}``).

    With ``run=False`` no job runs: the results are written from the jobs done so far, and
    ``study.json`` lists the others as pending (a study that spans sessions, reported
    between them). With ``restore=True`` the agents committed in ``out`` are first copied
    back into a study folder that lost them (:func:`~.restore.restore_results`; ``say``
    gets one line on it); without it, a study folder that holds none of the agents
    committed in ``out`` is refused (:func:`~.results.check_keeps_results`). With ``only``
    just the jobs whose names contain one of its strings run, with the jobs they wait for
    (:func:`~.plan.select_jobs`); the results are written from every job done."""
    layout = StudyLayout(Path(root) if root else Path("runs/study") / config.domain)
    out = Path(out) if out else Path("results") / config.domain
    jobs = plan_study(config, layout)
    if only:
        jobs = select_jobs(jobs, only)  # before anything is written: a bad pattern stops here
    if not restore:
        check_keeps_results(layout, out)  # a lost study folder would drop what is committed
    layout.root.mkdir(parents=True, exist_ok=True)
    if restore:
        say(describe(restore_results(config, layout, out)))
    (layout.root / "study_config.json").write_text(json.dumps(config.to_json(), indent=1))
    summary = run_jobs(jobs, layout.root, config.jobs, progress=progress) if run else RunSummary()
    results = write_results(config, layout, out, command, summary)
    return summary, results
