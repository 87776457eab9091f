"""founder-gym: the FOUNDER method (ICML 2025) as gymnasium task envs and agents.

``import founder_gym`` registers every ``founder/...`` gymnasium id. It loads no simulator,
renderer or torch; those are imported when an env or agent is made. It chooses headless
OpenGL for MuJoCo (``MUJOCO_GL=egl``) unless the variable is already set, so import it
before ``mujoco``.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")


from founder_gym.eval.evaluate import evaluate
from founder_gym.registry import register_all, registered_ids
from founder_gym.tasks import TASKS, TaskSpec, get_task, normalized_score, tasks_of_domain

__version__ = "0.1.0"

register_all()

__all__ = [
    "TASKS",
    "TaskSpec",
    "__version__",
    "evaluate",
    "get_task",
    "normalized_score",
    "registered_ids",
    "tasks_of_domain",
]
