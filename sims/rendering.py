"""Offscreen camera frames and videos of the MuJoCo scenes (``MUJOCO_GL=egl`` headless)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np


class OffscreenCamera:
    """Renders RGB frames of a model's camera (``MUJOCO_GL=egl`` on headless machines)."""

    def __init__(self, model: mujoco.MjModel, camera: str = "front", width=640, height=480):
        self.camera = camera
        self._renderer = mujoco.Renderer(model, height, width)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self.camera)
        return self._renderer.render().copy()


class RendersFront:
    """``render()`` of a world with ``model`` and ``data``: the ``front`` camera's RGB
    frame, the renderer made on first use."""

    _front_camera = None

    def render(self) -> np.ndarray:
        if self._front_camera is None:
            self._front_camera = OffscreenCamera(self.model)
        return self._front_camera.render(self.data)


def save_video(frames: list, path, frame_s: float) -> Path:
    """Write RGB frames as a GIF (Pillow) or MP4 (needs imageio with ffmpeg)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not frames:
        raise RuntimeError("no frames were rendered")
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(frame) for frame in frames]
        images[0].save(
            path, save_all=True, append_images=images[1:], duration=int(1000 * frame_s), loop=0
        )
        return path
    try:
        import imageio.v3 as iio
    except ImportError:
        raise RuntimeError(
            f"writing {path.suffix} needs imageio with ffmpeg "
            "(pip install imageio imageio-ffmpeg); or use a .gif path"
        ) from None
    iio.imwrite(path, np.stack(frames), fps=round(1 / frame_s))
    return path
