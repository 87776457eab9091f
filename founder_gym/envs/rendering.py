"""Fast headless MuJoCo rendering for 64x64 agent views.

Software OpenGL (Mesa) spends most of a frame on shadow maps, reflections and
multisampling. :class:`RenderSettings` turns them down; :class:`FastCamera` creates one
dm_control camera per env and reuses it for every frame.

The OpenGL backend is chosen by ``founder_gym.envs`` (``MUJOCO_GL=egl`` unless set).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control.mujoco.engine import Camera, Physics


@dataclass(frozen=True)
class RenderSettings:
    """How frames are rendered.

    Attributes:
        shadow_size: shadow map size in texels (0 disables the shadow map buffer).
        offscreen_samples: multisampling of the offscreen buffer (0 = none).
        shadows: draw shadows.
        reflections: draw floor reflections.
    """

    shadow_size: int = 0
    offscreen_samples: int = 0
    shadows: bool = False
    reflections: bool = False

    @classmethod
    def fast(cls) -> RenderSettings:
        """The default: no shadows, reflections or multisampling (4-10x faster here)."""
        return cls()

    @classmethod
    def mujoco_default(cls) -> RenderSettings:
        """MuJoCo's own defaults, for comparison in benchmarks."""
        return cls(shadow_size=4096, offscreen_samples=4, shadows=True, reflections=True)


def apply_model_settings(physics: Physics, settings: RenderSettings) -> None:
    """Set the model's render quality; must run before the first render of ``physics``."""
    physics.model.vis.quality.shadowsize = settings.shadow_size
    physics.model.vis.quality.offsamples = settings.offscreen_samples


class FastCamera:
    """One reusable camera rendering uint8 ``(H, W, 3)`` frames of a dm_control physics.

    Args:
        physics: the dm_control physics to render; :func:`apply_model_settings` is applied.
        height, width: frame size in pixels.
        camera_id: camera index or name in the model.
        settings: render quality.
    """

    def __init__(
        self,
        physics: Physics,
        height: int,
        width: int,
        camera_id: int | str,
        settings: RenderSettings | None = None,
    ) -> None:
        settings = settings or RenderSettings.fast()
        apply_model_settings(physics, settings)
        self._camera = Camera(physics, height=height, width=width, camera_id=camera_id)
        flags = self._camera.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(settings.shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(settings.reflections)

    def render(self) -> np.ndarray:
        """Render the current physics state, a new uint8 ``(H, W, 3)`` array."""
        # dm_control returns a flipped view of its pixel buffer, which the next frame reuses.
        return np.ascontiguousarray(self._camera.render())

    def close(self) -> None:
        """Free the camera's scene."""
        self._camera.scene.free()
