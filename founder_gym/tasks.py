"""Task metadata: one table of every task, its default prompt and its normalisation scores.

The DMC and kitchen rows are the FOUNDER paper's prompt table (prompt, expert and random
score), as are the MineDojo prompts. The
``reach`` rows belong to the toy task family of this package; their scores were measured
with ``benchmarks/reach_scores.py`` (a scripted straight-line expert and a uniform random
policy, 1000 episodes each) and are checked by the tests.

Normalised score: ``(R - random) / (expert - random)``.
"""

from __future__ import annotations

from dataclasses import dataclass

ENV_NAMESPACE = "founder"
ENV_VERSION = 0


@dataclass(frozen=True)
class TaskSpec:
    """One task of the registry.

    Attributes:
        name: task name, ``"{domain}-{task}"`` (e.g. ``"cheetah-run"``).
        domain: embodiment family (``"cheetah"``, ``"walker"``, ..., ``"reach"``).
        prompt: the default text prompt the agent is told.
        expert_score: episode return of a specialised expert (normalisation upper end).
        random_score: episode return of a random policy (normalisation lower end).
        episode_steps: agent steps per episode (after action repeat).
        metric: what the normalised score is computed from: ``"return"`` (the episode's
            ground-truth return) or ``"success"`` (1 if the task was achieved at any step of
            the episode, else 0; the success rate over episodes).
    """

    name: str
    domain: str
    prompt: str
    expert_score: float
    random_score: float
    episode_steps: int
    metric: str = "return"

    @property
    def task(self) -> str:
        """The task part of the name (``"run"`` for ``"cheetah-run"``)."""
        return self.name[len(self.domain) + 1 :]

    @property
    def env_id(self) -> str:
        """The gymnasium id, ``"founder/{name}-v0"``."""
        return f"{ENV_NAMESPACE}/{self.name}-v{ENV_VERSION}"


_DMC_STEPS = 500  # 1000 simulator control steps with action repeat 2
_REACH_STEPS = 100
_KITCHEN_STEPS = 140  # 280 kitchen steps with action repeat 2
_CRAFTER_STEPS = 500
_MINEDOJO_STEPS = 500

# (name, prompt, expert, random): the paper's prompt table.
_DMC_ROWS: tuple[tuple[str, str, float, float], ...] = (
    ("cheetah-stand", "standing on the floor like a human", 930, 5),
    ("cheetah-run", "running like a quadruped", 890, 9),
    ("cheetah-flip", "quadruped rotating flips", 990, 250),
    ("walker-stand", "standing up straight like a human", 970, 150),
    ("walker-walk", "walk fast clean like a human", 960, 45),
    ("walker-run", "run fast clean like a human", 770, 30),
    ("walker-flip", "doing backflips", 720, 20),
    ("stickman-stand", "standing like a human", 970, 70),
    ("stickman-walk", "robot walk fast clean like a human", 960, 35),
    ("stickman-run", "robot run fast clean like a human", 830, 25),
    ("stickman-flip", "doing flips like a human", 790, 45),
    ("quadruped-stand", "spider standing", 990, 15),
    ("quadruped-walk", "walking fast clean like a quadruped spider", 960, 10),
    ("quadruped-run", "running fast clean like a quadruped spider", 930, 10),
)

# (name, prompt, expert, random): measured by benchmarks/reach_scores.py.
_REACH_ROWS: tuple[tuple[str, str, float, float], ...] = (
    ("reach-top-left", "move to the top left corner", -4.1, -118.5),
    ("reach-top-right", "move to the top right corner", -3.9, -116.5),
    ("reach-bottom-left", "move to the bottom left corner", -4.1, -118.8),
    ("reach-bottom-right", "move to the bottom right corner", -4.0, -117.9),
    ("reach-center", "move to the center of the arena", -1.4, -77.7),
)


# Success-rate tasks: expert 1, random 0, so the normalised score is the success rate.
# Kitchen prompts are the paper's; Crafter prompts map onto Crafter achievements
# (see founder_gym.envs.crafter); MineDojo prompts are the paper's (MineDojo's own).
_KITCHEN_ROWS: tuple[tuple[str, str], ...] = (
    ("kitchen-light", "activate the light"),
    ("kitchen-slide", "slide cabinet above the knobs"),
    ("kitchen-microwave", "opening the microwave fully open"),
    ("kitchen-burner", "the burner becomes red"),
    ("kitchen-kettle", "pushing up the kettle"),
)
_CRAFTER_ROWS: tuple[tuple[str, str], ...] = (
    ("crafter-hunt-cow", "hunt a cow"),
    ("crafter-chop-trees", "chop trees to obtain log"),
    ("crafter-drink-water", "drink water"),
    ("crafter-collect-sapling", "collect a sapling"),
    ("crafter-place-table", "place a crafting table"),
    ("crafter-defeat-zombie", "defeat a zombie"),
)
_MINEDOJO_ROWS: tuple[tuple[str, str], ...] = (
    ("minedojo-hunt-cow", "hunt a cow"),
    ("minedojo-shear-sheep", "shear a sheep"),
    ("minedojo-chop-trees", "chop trees to obtain log"),
    ("minedojo-milk-cow", "obtain milk from a cow"),
    ("minedojo-hunt-sheep", "hunt a sheep"),
)


def _build_table() -> dict[str, TaskSpec]:
    table: dict[str, TaskSpec] = {}
    for rows, steps in ((_DMC_ROWS, _DMC_STEPS), (_REACH_ROWS, _REACH_STEPS)):
        for name, prompt, expert, random in rows:
            domain = name.split("-", 1)[0]
            table[name] = TaskSpec(name, domain, prompt, float(expert), float(random), steps)
    for rows, steps in (
        (_KITCHEN_ROWS, _KITCHEN_STEPS),
        (_CRAFTER_ROWS, _CRAFTER_STEPS),
        (_MINEDOJO_ROWS, _MINEDOJO_STEPS),
    ):
        for name, prompt in rows:
            domain = name.split("-", 1)[0]
            table[name] = TaskSpec(name, domain, prompt, 1.0, 0.0, steps, metric="success")
    return table


TASKS: dict[str, TaskSpec] = _build_table()

DMC_DOMAINS: tuple[str, ...] = ("cheetah", "walker", "stickman", "quadruped")
OPTIONAL_DOMAINS: dict[str, str] = {"minedojo": "minedojo"}  # domain -> package it needs
# Domains whose envs act in Discrete / MultiDiscrete spaces always (reach's default is Box).
DISCRETE_ACTION_DOMAINS: tuple[str, ...] = ("crafter", "minedojo")


def _strip_id(task_or_id: str) -> str:
    """Accept ``"cheetah-run"``, ``"founder/cheetah-run-v0"`` or ``"founder/cheetah-run"``."""
    name = task_or_id
    prefix = f"{ENV_NAMESPACE}/"
    if name.startswith(prefix):
        name = name[len(prefix) :]
    suffix = f"-v{ENV_VERSION}"
    if name.endswith(suffix):
        name = name[: -len(suffix)]
    return name


def get_task(task_or_id: str) -> TaskSpec:
    """Return the :class:`TaskSpec` of a task name or gymnasium id.

    Raises:
        KeyError: the task is unknown; the message lists the known tasks.
    """
    if not isinstance(task_or_id, str):
        raise TypeError(
            f"task must be a task name or env id string, got {type(task_or_id).__name__}"
        )
    name = _strip_id(task_or_id)
    if name not in TASKS:
        known = ", ".join(sorted(TASKS))
        raise KeyError(f"unknown task {task_or_id!r}; known tasks: {known}")
    return TASKS[name]


def tasks_of_domain(domain: str) -> list[TaskSpec]:
    """All tasks of one domain, in table order.

    Raises:
        KeyError: no task has this domain.
    """
    found = [spec for spec in TASKS.values() if spec.domain == domain]
    if not found:
        domains = sorted({spec.domain for spec in TASKS.values()})
        raise KeyError(f"unknown domain {domain!r}; known domains: {', '.join(domains)}")
    return found


def episode_score(task_id: str, episode_return: float, success: bool) -> float:
    """The value a task normalises: its return, or its success for success-rate tasks."""
    return float(success) if get_task(task_id).metric == "success" else float(episode_return)


def normalized_score(task_id: str, episode_return: float) -> float:
    """Normalise an episode score with the task's random and expert scores.

    Args:
        task_id: task name (``"cheetah-run"``) or gymnasium id (``"founder/cheetah-run-v0"``).
        episode_return: undiscounted ground-truth return of one episode; for tasks whose
            ``metric`` is ``"success"``, the episode's success (0 or 1), see
            :func:`episode_score`.

    Returns:
        ``(episode_return - random) / (expert - random)``: 0 is random, 1 is expert.
    """
    spec = get_task(task_id)
    return (float(episode_return) - spec.random_score) / (spec.expert_score - spec.random_score)


def resolve_domain(env_id_or_domain: str) -> str:
    """The domain of an env id, task name or domain name.

    Raises:
        ValueError: none of them.
    """
    try:
        tasks_of_domain(env_id_or_domain)
        return env_id_or_domain
    except (KeyError, ValueError):
        pass
    try:
        return get_task(env_id_or_domain).domain
    except (KeyError, ValueError) as error:
        raise ValueError(
            f"{env_id_or_domain!r} is neither a domain, a task nor an env id"
        ) from error
