"""Task environments: pixels, a text or video prompt goal and a ground-truth reward.

- ``prompt_env``, ``prompts``: the base class of every task env and the prompt goal spaces.
- ``dmc``, ``dmc_tasks``: DeepMind Control locomotion (cheetah, walker, quadruped) with the
  paper's extra stand and flip tasks; ``stickman`` (with ``assets/stickman.xml``): our planar
  humanoid, a dm_control domain of its own.
- ``kitchen``: Franka Kitchen (gymnasium-robotics ``FrankaKitchen-v1``) tasks.
- ``crafter``, ``crafter_view``: Crafter tasks and faster, pixel-identical drop-in views.
- ``minedojo``: MineDojo (Minecraft) tasks; needs the optional ``minedojo`` package.
- ``reach``: the toy ``reach`` family, a point in a 2D arena drawn with numpy.
- ``rendering``: fast headless MuJoCo rendering of the 64x64 views.
- ``wrappers``: adapters to other libraries (stable-baselines3 observations).

Env classes are imported lazily by gymnasium's entry points (see :mod:`founder_gym.registry`),
so importing this package loads no simulator. It does choose the headless OpenGL backend
(``MUJOCO_GL=egl``) unless the user set one, before anything can import mujoco.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
