"""Fast headless MuJoCo rendering for 64x64 agent views (dm_control and plain MuJoCo).

Software OpenGL (Mesa) spends most of a frame on shadow maps, reflections and
multisampling. :class:`RenderSettings` turns them down; :class:`FastCamera` creates one
dm_control camera per env and reuses it for every frame.

The OpenGL backend is chosen by ``founder_gym.envs`` (``MUJOCO_GL=egl`` unless set).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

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


def apply_model_settings(model: Any, settings: RenderSettings) -> None:
    """Set a model's render quality (``mujoco.MjModel`` or dm_control's wrapper).

    Must run before the first render context of the model is made.
    """
    model.vis.quality.shadowsize = settings.shadow_size
    model.vis.quality.offsamples = settings.offscreen_samples


def apply_scene_flags(scene: mujoco.MjvScene, settings: RenderSettings) -> None:
    """Switch a scene's shadows and reflections as ``settings`` say."""
    scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(settings.shadows)
    scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(settings.reflections)


@dataclass(frozen=True)
class CameraView:
    """A free camera looking at a point: MuJoCo's ``mjvCamera`` orbit parameters.

    Attributes:
        distance: from the look-at point, in metres.
        lookat: the point looked at, ``(x, y, z)``.
        azimuth: degrees around the vertical axis.
        elevation: degrees above (positive) or below (negative) the horizon.
    """

    distance: float
    lookat: tuple[float, float, float]
    azimuth: float
    elevation: float

    def to_mjv(self) -> mujoco.MjvCamera:
        """The equivalent ``mujoco.MjvCamera``."""
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.distance = self.distance
        camera.lookat[:] = self.lookat
        camera.azimuth = self.azimuth
        camera.elevation = self.elevation
        return camera


class FreeCameraRenderer:
    """Render a plain ``mujoco.MjModel`` from a :class:`CameraView` (one reusable renderer).

    Args:
        model: the model; :func:`apply_model_settings` is applied to it.
        height, width: frame size in pixels.
        view: where the camera is.
        settings: render quality.
        scene_option: which geom groups are drawn (default: MuJoCo's, groups 0-2).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        height: int,
        width: int,
        view: CameraView,
        settings: RenderSettings | None = None,
        scene_option: mujoco.MjvOption | None = None,
    ) -> None:
        settings = settings or RenderSettings.fast()
        apply_model_settings(model, settings)
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        apply_scene_flags(self._renderer.scene, settings)
        self._camera = view.to_mjv()
        self._option = scene_option or mujoco.MjvOption()

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """Render ``data``, a new uint8 ``(H, W, 3)`` array."""
        self._renderer.update_scene(data, camera=self._camera, scene_option=self._option)
        return self._renderer.render().copy()

    def close(self) -> None:
        """Free the GL context."""
        self._renderer.close()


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
        apply_model_settings(physics.model, settings)
        self._camera = Camera(physics, height=height, width=width, camera_id=camera_id)
        apply_scene_flags(self._camera.scene, settings)

    def render(self) -> np.ndarray:
        """Render the current physics state, a new uint8 ``(H, W, 3)`` array."""
        # dm_control returns a flipped view of its pixel buffer, which the next frame reuses.
        return np.ascontiguousarray(self._camera.render())

    def close(self) -> None:
        """Free the camera's scene."""
        self._camera.scene.free()
