"""Stage health: each trained stage's held-out diagnostic against a reference that needs no
learning.

=============  ==========================================  =================================
stage          measure (held out)                          reference
=============  ==========================================  =================================
world model    reconstruction MSE per pixel                copy-last-frame and mean-image MSE
aligner        cos(aligner(text), clip) - cos(text, clip)  0 (the aligner must help)
mapping        rate of Q(e)'s state closer to the true     0.5 (chance)
               state than to a random one
distance       Spearman(prediction, true step gap)         0 (no ranking)
behaviour      imagined reward, last fifth - first fifth   0 (the reward must rise)
=============  ==========================================  =================================

The judges here are pure functions of the plain diagnostic dicts the stages write (and of
the reward curve of a policy); a stage calls :func:`warn_if_unhealthy` on its verdict, and
``founder-gym doctor RUN`` (:mod:`founder_gym.eval.doctor`) judges a run from its files.
A verdict is ``healthy=True`` (beats its reference), ``False`` (does not: the warning names
the remedy) or ``None`` (not checked: not trained, or nothing to compare, with the reason).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger("founder_gym")


@dataclass(frozen=True)
class HealthThresholds:
    """The margins a stage must beat its reference by.

    Attributes:
        wm_max_ratio: held-out reconstruction MSE / the better of the copy-last-frame and
            mean-image MSE must stay below this (1.0: it must beat both).
        distance_min_spearman: Spearman of predicted distance vs true gap on held-out positive
            pairs (0 is no ranking; with ~250 positive pairs chance has a spread of ~0.06).
        mapping_margin: closer-to-true rate above the chance 0.5 (~3 spreads of chance with
            the ~280 held-out pairs of a tiny run).
        behaviour_min_rise: rise of the imagined reward (mean of the last fifth of the logged
            values minus the first fifth), in reward units (the rewards are bounded: -D in
            [-1, 0], cosines in [-1, 1]).
        behaviour_min_points: logged reward values needed to judge a trend.
        aligner_min_gain: text-to-clip cosine gain of the aligner (0: it must help).
    """

    wm_max_ratio: float = 1.0
    distance_min_spearman: float = 0.1
    mapping_margin: float = 0.1
    behaviour_min_rise: float = 0.01
    behaviour_min_points: int = 5
    aligner_min_gain: float = 0.0


THRESHOLDS = HealthThresholds()
CHANCE = 0.5  # the closer-to-true rate of a mapping that knows nothing

METRICS = {  # what each stage's value measures (held out)
    "world model": "recon mse",
    "aligner": "cos gain",
    "mapping": "closer-to-true",
    "distance": "spearman(gap)",
    "behaviour": "reward rise",
}
REMEDIES = {  # what to do when a stage is unhealthy (short: a column of the table)
    "world model": "more steps (--stage-steps wm=N) or more data",
    "aligner": "more steps (--stage-steps aligner=N) or more data",
    "mapping": "more steps (--stage-steps mapping=N) or more data",
    "distance": "more steps (--stage-steps distance=N) or more data",
    "behaviour": "more steps (--steps N); check mapping and distance",
}


@dataclass(frozen=True)
class StageHealth:
    """One stage's verdict.

    Attributes:
        stage: e.g. ``"world model"``, ``"mapping mini-..."``, ``"behaviour POLICY"``.
        metric: what ``value`` measures.
        value: the held-out number (``None`` when not checked).
        reference: what it is compared with, with the reference's number(s).
        healthy: ``True`` beats the reference, ``False`` does not, ``None`` not checked.
        remedy: what to do when unhealthy.
        detail: the reason when not checked, or more numbers.
    """

    stage: str
    metric: str
    value: float | None
    reference: str
    healthy: bool | None
    remedy: str = ""
    detail: str = ""

    @property
    def status(self) -> str:
        return {True: "OK", False: "UNHEALTHY", None: "not checked"}[self.healthy]


def _num(value: float | None) -> str:
    return "-" if value is None else f"{value:.4g}"


def _finite(value: Any) -> float | None:
    """``value`` as a float when it is a finite number, else ``None``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def not_checked(stage: str, metric: str, reason: str) -> StageHealth:
    """A stage that could not be judged (not trained, no diagnostic...)."""
    return StageHealth(stage, metric, None, "-", None, "", reason)


def _judged(
    kind: str,
    stage: str,
    metric: str,
    value: float,
    reference: str,
    healthy: bool,
    detail: str = "",
) -> StageHealth:
    """A judged verdict; ``kind`` (a key of :data:`REMEDIES`) gives the remedy."""
    remedy = "" if healthy else REMEDIES[kind]
    return StageHealth(stage, metric, value, reference, healthy, remedy, detail)


def world_model_health(
    quality: Mapping[str, Any], thresholds: HealthThresholds = THRESHOLDS
) -> StageHealth:
    """Unhealthy unless the held-out ``recon_mse`` beats both ``copy_mse`` (copy the last
    context frame) and ``mean_image_mse`` (the dataset's mean image) of ``eval.json``."""
    stage, metric = "world model", METRICS["world model"]
    missing = [k for k in ("recon_mse", "copy_mse", "mean_image_mse") if k not in quality]
    if missing:
        return not_checked(stage, metric, f"eval.json has no {', '.join(missing)}")
    copy, mean = _finite(quality["copy_mse"]), _finite(quality["mean_image_mse"])
    if copy is None or mean is None:
        return not_checked(stage, metric, "eval.json has non-finite reference errors")
    recon = _finite(quality["recon_mse"])
    reference = f"< copy {_num(copy)} & mean {_num(mean)}"
    healthy = recon is not None and recon < thresholds.wm_max_ratio * min(copy, mean)
    detail = f"copy: last frame, mean: mean image; open-loop {_num(_finite(quality.get('openloop_mse')))}"
    if "step" in quality:
        detail += f", step {quality['step']}"
    value = recon if recon is not None else math.nan
    return _judged("world model", stage, metric, value, reference, healthy, detail)


def distance_health(
    diagnostic: Mapping[str, Any],
    stage: str = "distance",
    thresholds: HealthThresholds = THRESHOLDS,
) -> StageHealth:
    """Spearman of the predicted distance against the true step gap of held-out positive
    pairs must exceed ``distance_min_spearman`` (a constant prediction, NaN, is unhealthy)."""
    metric = METRICS["distance"]
    if "spearman_positive_gap" not in diagnostic:
        return not_checked(stage, metric, "diagnostic.json has no spearman_positive_gap")
    value = _finite(diagnostic["spearman_positive_gap"])
    reference = f"> {thresholds.distance_min_spearman:g}"
    healthy = value is not None and value > thresholds.distance_min_spearman
    detail = (
        f"mean pred {_num(_finite(diagnostic.get('mean_pred_positive')))} positives, "
        f"{_num(_finite(diagnostic.get('mean_pred_negative')))} negatives"
    )
    if value is None:
        detail = "constant or non-finite predictions; " + detail
    return _judged(
        "distance",
        stage,
        metric,
        value if value is not None else math.nan,
        reference,
        healthy,
        detail,
    )


def mapping_health(
    diagnostic: Mapping[str, Any],
    stage: str = "mapping",
    thresholds: HealthThresholds = THRESHOLDS,
) -> StageHealth:
    """The held-out rate of Q(e)'s state being closer to the true state than to a random one
    must exceed chance (0.5) by ``mapping_margin``."""
    metric = METRICS["mapping"]
    value = _finite(diagnostic.get("closer_to_true_than_random"))
    if value is None:
        return not_checked(stage, metric, "diagnostic.json has no closer_to_true_than_random")
    bar = CHANCE + thresholds.mapping_margin
    reference = f"> {bar:g} (chance {CHANCE:g})"
    ratio = _finite(diagnostic.get("ratio"))
    detail = f"distance ratio true/random {_num(ratio)}" if ratio is not None else ""
    return _judged("mapping", stage, metric, value, reference, value > bar, detail)


def behaviour_health(
    rewards: Sequence[float], stage: str = "behaviour", thresholds: HealthThresholds = THRESHOLDS
) -> StageHealth:
    """The imagined reward must rise over training: the mean of the last fifth of the logged
    values minus the mean of the first fifth must exceed ``behaviour_min_rise``."""
    metric = METRICS["behaviour"]
    values = [float(r) for r in rewards if _finite(r) is not None]
    need = thresholds.behaviour_min_points
    if len(values) < need:
        return not_checked(
            stage, metric, f"{len(values)} logged reward values, {need} needed for a trend"
        )
    fifth = max(len(values) // 5, 1)
    first, last = sum(values[:fifth]) / fifth, sum(values[-fifth:]) / fifth
    reference = f"> {thresholds.behaviour_min_rise:g}"
    detail = f"imagined reward {first:.4g} -> {last:.4g} ({len(values)} values)"
    return _judged(
        "behaviour",
        stage,
        metric,
        last - first,
        reference,
        last - first > thresholds.behaviour_min_rise,
        detail,
    )


def aligner_health(
    diagnostic: Mapping[str, Any], stage: str = "aligner", thresholds: HealthThresholds = THRESHOLDS
) -> StageHealth:
    """The aligner must raise the held-out text-to-clip cosine: ``gain`` (cos(aligner(text),
    clip) - cos(text, clip)) above ``aligner_min_gain``. A diagnostic with ``checked: false``
    (no captioner for the domain) is not checked, with its reason."""
    metric = METRICS["aligner"]
    if not diagnostic.get("checked", True):
        return not_checked(stage, metric, str(diagnostic.get("reason", "not checked")))
    value = _finite(diagnostic.get("gain"))
    if value is None:
        return not_checked(stage, metric, "the diagnostic has no finite gain")
    reference = f"> {thresholds.aligner_min_gain:g}"
    detail = (
        f"text-clip cos {_num(_finite(diagnostic.get('cosine_text_clip')))} -> "
        f"{_num(_finite(diagnostic.get('cosine_aligned_clip')))} ({diagnostic.get('clips', '?')} clips)"
    )
    return _judged(
        "aligner", stage, metric, value, reference, value > thresholds.aligner_min_gain, detail
    )


def read_metric(path: str | Path, key: str = "reward") -> list[float]:
    """The values of ``key`` in a ``metrics.jsonl`` file, in order (``[]`` when absent)."""
    path = Path(path)
    if not path.is_file():
        return []
    values = []
    for line in path.read_text().splitlines():
        if line.strip():
            row = json.loads(line)
            if key in row:
                values.append(float(row[key]))
    return values


def warn_if_unhealthy(health: StageHealth) -> StageHealth:
    """Log one warning line naming the stage, the number, the reference and the remedy when
    ``health`` is unhealthy; returns ``health``."""
    if health.healthy is False:
        log.warning(
            "%s is UNHEALTHY: %s = %s, reference %s (%s); remedy: %s",
            health.stage,
            health.metric,
            _num(health.value),
            health.reference,
            health.detail,
            health.remedy,
        )
    return health


HEADER = ("stage", "metric", "value", "reference", "status", "remedy / note")
STAGE_WIDTH, NOTE_WIDTH = 48, 50  # cut beyond these in the plain table (one screen)
KEPT_TAIL = 16  # a long stage name keeps its end: a policy's prompt hash and seed


def _cells(row: StageHealth) -> tuple[str, ...]:
    note = row.remedy if row.healthy is False else row.detail
    return (row.stage, row.metric, _num(row.value), row.reference, row.status, note)


def _cut(text: str, width: int, tail: int = 0) -> str:
    """``text`` cut to ``width`` characters with ``...``, keeping its last ``tail`` ones."""
    if len(text) <= width:
        return text
    head = width - 3 - tail
    return text[:head] + "..." + (text[len(text) - tail :] if tail else "")


def health_counts(rows: Sequence[StageHealth]) -> str:
    """``"3 OK, 1 UNHEALTHY, 2 not checked"``."""
    counts = {s: sum(r.status == s for r in rows) for s in ("OK", "UNHEALTHY", "not checked")}
    return ", ".join(f"{n} {s}" for s, n in counts.items())


def format_health(rows: Sequence[StageHealth], markdown: bool = False) -> str:
    """A one-screen table of every stage's verdict, with the counts below it (a Markdown
    table, nothing cut, with ``markdown``; else long stage names and notes are cut)."""
    cells = [_cells(r) for r in rows]
    if markdown:
        escape = [tuple(c.replace("|", "\\|") for c in row) for row in cells]
        lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
        lines += ["| " + " | ".join(row) + " |" for row in escape]
        return "\n".join([*lines, "", f"Health: {health_counts(rows)}."])
    cells = [(_cut(c[0], STAGE_WIDTH, KEPT_TAIL), *c[1:-1], _cut(c[-1], NOTE_WIDTH)) for c in cells]
    widths = [max(len(c[i]) for c in [HEADER, *cells]) for i in range(len(HEADER))]

    def line(row: tuple[str, ...]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()

    rule = "  ".join("-" * w for w in widths)
    table = [line(HEADER), rule, *[line(c) for c in cells]]
    return "\n".join([*table, f"health: {health_counts(rows)}"])
