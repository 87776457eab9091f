"""Named dataset mixtures: what ``founder-gym collect DOMAIN --recipe NAME`` collects.

``cpu-small-{domain}``: sized to collect in well under an hour on a 2-core machine. For DMC
about 100k transitions: a sixth correlated random, a sixth RND exploration, two thirds
expert episodes of the domain's tasks (the paper's task subsets; cheetah adds stand so that
both demo prompts have data), recorded from the shipped experts' early, middle and final
snapshots with action noise (a training buffer's spread, see
:mod:`founder_gym.data.expert_rollout`). Kitchen and Crafter record every task's scripted
expert the same way.

``paper-{domain}``: the paper's composition and sizes (its appendix table "Datasets
composition"; Plan2Explore data is collected by the RND explorer here), for a bigger machine.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Part:
    """One source of a dataset: a policy on a task, for a number of transitions."""

    policy: str
    task: str
    steps: int


SMALL_DMC_STEPS = 100_000
PAPER_EXPLORE_STEPS = 1_000_000

_EXPERT_TASKS_SMALL: dict[str, tuple[str, ...]] = {
    "cheetah": ("stand", "run"),
    "walker": ("stand", "walk", "run"),
    "stickman": ("stand", "walk", "run"),
    "quadruped": ("stand", "walk", "run"),
}
_KITCHEN_TASKS = ("light", "slide", "microwave", "burner", "kettle")
_CRAFTER_TASKS = (
    "hunt-cow",
    "chop-trees",
    "drink-water",
    "collect-sapling",
    "place-table",
    "defeat-zombie",
)
_PAPER: dict[str, tuple[tuple[str, int], ...]] = {
    "cheetah": (("run", 820_000),),
    "walker": (("stand", 500_000), ("walk", 500_000), ("run", 500_000)),
    "stickman": (("stand", 500_000), ("walk", 500_000), ("run", 500_000)),
    "quadruped": (("stand", 500_000), ("walk", 500_000), ("run", 500_000)),
    "kitchen": (
        ("light", 700_000),
        ("slide", 700_000),
        ("microwave", 700_000),
        ("burner", 700_000),
    ),
}
_PAPER_EXPLORE: dict[str, int] = {"kitchen": 800_000}


def _small(domain: str) -> tuple[Part, ...]:
    if domain in _EXPERT_TASKS_SMALL:
        tasks = _EXPERT_TASKS_SMALL[domain]
        sixth = SMALL_DMC_STEPS // 6
        expert = (SMALL_DMC_STEPS - 2 * sixth) // len(tasks)
        first = f"{domain}-{tasks[0]}"
        return (
            Part("random", first, sixth),
            Part("explore", first, sixth),
            *(Part("expert", f"{domain}-{t}", expert) for t in tasks),
        )
    if domain == "kitchen":  # about 40 rendered steps/s per worker: 42k transitions
        return (
            Part("random", "kitchen-microwave", 6_000),
            Part("explore", "kitchen-microwave", 6_000),
            *(Part("expert", f"kitchen-{t}", 6_000) for t in _KITCHEN_TASKS),
        )
    if domain == "crafter":
        return (
            Part("random", "crafter-hunt-cow", 20_000),
            Part("explore", "crafter-hunt-cow", 20_000),
            *(Part("expert", f"crafter-{t}", 10_000) for t in _CRAFTER_TASKS),
        )
    if domain == "reach":
        return (
            Part("random", "reach-center", 10_000),
            *(
                Part("expert", f"reach-{t}", 2_500)
                for t in ("top-left", "top-right", "bottom-left", "bottom-right")
            ),
        )
    raise KeyError(domain)


def _paper(domain: str) -> tuple[Part, ...]:
    if domain not in _PAPER:
        raise KeyError(domain)
    parts = tuple(Part("expert", f"{domain}-{t}", n) for t, n in _PAPER[domain])
    explore = _PAPER_EXPLORE.get(domain, PAPER_EXPLORE_STEPS)
    return (Part("explore", parts[0].task, explore), *parts)


def recipe(name: str, domain: str) -> tuple[Part, ...]:
    """The parts of recipe ``name`` for ``domain``.

    Raises:
        ValueError: unknown recipe, or a recipe for another domain.
    """
    for prefix, build in (("cpu-small-", _small), ("paper-", _paper)):
        if name.startswith(prefix):
            recipe_domain = name[len(prefix) :]
            if recipe_domain != domain:
                raise ValueError(f"recipe {name!r} is for domain {recipe_domain!r}, not {domain!r}")
            try:
                return build(domain)
            except KeyError:
                break
    raise ValueError(
        f"unknown recipe {name!r} for domain {domain!r}; known: {', '.join(known_recipes())}"
    )


def known_recipes() -> list[str]:
    """Every recipe name."""
    small = [*_EXPERT_TASKS_SMALL, "kitchen", "crafter", "reach"]
    return [f"cpu-small-{d}" for d in small] + [f"paper-{d}" for d in _PAPER]
