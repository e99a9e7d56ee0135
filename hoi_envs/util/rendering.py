"""Headless rendering: a camera that follows the humanoid, frames to mp4/PNG.

Works with ``MUJOCO_GL=egl`` (Mesa software rendering on machines without a GPU; set before
``mujoco`` creates its first GL context -- :func:`ensure_headless_gl` does it).

NOTE: creating a MuJoCo GL context and then letting torch load triton segfaults; importing
``torch._dynamo`` before the first ``mujoco.Renderer`` avoids it. :func:`make_renderer`
does that when torch is installed.

Video: H.264 through the ffmpeg binary of ``imageio-ffmpeg`` when available (plays
everywhere), else OpenCV's ``mp4v`` (OpenCV's wheel has no H.264 encoder).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass

import numpy as np

from hoi_envs.util.io import atomic_path

DEFAULT_RENDER_SIZE: tuple[int, int] = (640, 480)
"""Default frame size (width, height) in pixels of every renderer and video."""
DEFAULT_WIDTH, DEFAULT_HEIGHT = DEFAULT_RENDER_SIZE


def ensure_headless_gl() -> None:
    """Select EGL for MuJoCo (and PyOpenGL) unless the user chose a backend."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


def _preload_torch_dynamo() -> None:
    try:
        import torch._dynamo  # noqa: F401
    except ImportError:  # torch is optional for rendering
        pass


@dataclass
class FollowCamera:
    """A free camera looking at a body from a fixed offset (azimuth/elevation/distance).

    Attributes:
        body: Name of the body to follow (``"pelvis"`` for the humanoid).
        distance: Camera distance (m).
        azimuth: Degrees about the vertical.
        elevation: Degrees (negative looks down).
        lookat_offset: Added to the body position (m).
    """

    body: str = "pelvis"
    distance: float = 3.2
    azimuth: float = 135.0
    elevation: float = -18.0
    lookat_offset: tuple[float, float, float] = (0.0, -0.3, 0.0)

    def apply(self, model, data, cam) -> None:
        """Point ``cam`` (an ``MjvCamera``) at the followed body."""
        import mujoco

        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, self.body)
        target = data.xpos[bid] if bid >= 0 else np.zeros(3)
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = target + np.asarray(self.lookat_offset)
        cam.lookat[2] = max(cam.lookat[2], 0.6)
        cam.distance = self.distance
        cam.azimuth = self.azimuth
        cam.elevation = self.elevation


def make_renderer(model, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT):
    """A ``mujoco.Renderer`` (headless-safe), with the floor reflection off for speed."""
    ensure_headless_gl()
    _preload_torch_dynamo()
    import mujoco

    width = min(width, int(model.vis.global_.offwidth))
    height = min(height, int(model.vis.global_.offheight))
    # NOTE: with software rendering (llvmpipe) the floor reflection costs ~4x: ~11 fps at
    # 640x480 with it, ~45 fps without (benchmarks/render_fps.py measures both).
    model.mat_reflectance[:] = 0.0
    return mujoco.Renderer(model, height=height, width=width)


def render_frame(renderer, data, camera: FollowCamera | str | None = None) -> np.ndarray:
    """One RGB frame (H, W, 3) uint8 from a follow camera or a named model camera."""
    import mujoco

    if isinstance(camera, str):
        renderer.update_scene(data, camera=camera)
    else:
        cam = mujoco.MjvCamera()
        (camera or FollowCamera()).apply(renderer.model, data, cam)
        renderer.update_scene(data, camera=cam)
    return renderer.render().copy()


def _ffmpeg_exe() -> str | None:
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return shutil.which("ffmpeg")


def write_video(frames: list[np.ndarray] | np.ndarray, path: str | os.PathLike, fps: float) -> str:
    """Write RGB frames as an mp4; returns the codec used (``"h264"`` or ``"mp4v"``).

    The file appears atomically (written to a temporary name, then renamed).

    Raises:
        ValueError: If there are no frames or they are not (H, W, 3) uint8.
    """
    frames = [np.asarray(f) for f in frames]
    if not frames:
        raise ValueError(f"no frames to write to {path}")
    h, w = frames[0].shape[:2]
    if any(f.shape != (h, w, 3) or f.dtype != np.uint8 for f in frames):
        raise ValueError("frames must all be (H, W, 3) uint8 of the same size")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    codec = "h264"
    with atomic_path(path) as tmp_path:
        tmp = str(tmp_path)
        exe = _ffmpeg_exe()
        ok = False
        if exe is not None:
            cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"]
            cmd += ["-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-an", "-vcodec", "libx264"]
            cmd += ["-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", tmp]
            proc = subprocess.run(cmd, input=b"".join(f.tobytes() for f in frames), check=False)
            ok = proc.returncode == 0 and os.path.getsize(tmp) > 0
        if not ok:
            import cv2

            codec = "mp4v"
            writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
            for f in frames:
                writer.write(f[:, :, ::-1])
            writer.release()
    return codec


def write_png(frame: np.ndarray, path: str | os.PathLike) -> None:
    """Write one RGB frame as PNG (atomically)."""
    import cv2

    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), np.ascontiguousarray(frame[:, :, ::-1])):
            raise OSError(f"could not write {path}")
