"""Task environments: DeepMind Control locomotion (with our stickman) and the toy ``reach`` family.

Env classes are imported lazily by gymnasium's entry points (see :mod:`founder_gym.registry`),
so importing this package loads no simulator. It does choose the headless OpenGL backend
(``MUJOCO_GL=egl``) unless the user set one, before anything can import mujoco.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
