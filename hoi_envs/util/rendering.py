"""Headless rendering: a camera that follows the humanoid, frames to mp4/PNG.

Works with ``MUJOCO_GL=egl`` (Mesa software rendering on machines without a GPU; set before
``mujoco`` creates its first GL context -- :func:`ensure_headless_gl` does it).

NOTE: creating a MuJoCo GL context and then letting torch load triton segfaults; importing
``torch._dynamo`` before the first ``mujoco.Renderer`` avoids it. :func:`make_renderer`
does that when torch is installed.

Video: :class:`VideoWriter` streams frames to the encoder as they are rendered (no clip is
held in memory): H.264 through the ffmpeg binary of ``imageio-ffmpeg`` when available
(plays everywhere), else OpenCV's ``mp4v`` (OpenCV's wheel has no H.264 encoder).
"""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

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


@functools.lru_cache(maxsize=1)
def _h264_ffmpeg() -> str | None:
    """An ffmpeg binary with the libx264 encoder (imageio-ffmpeg's, else one on PATH)."""
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        exe = shutil.which("ffmpeg")
    if exe is None:
        return None
    try:
        listed = subprocess.run([exe, "-hide_banner", "-encoders"], capture_output=True,
                                timeout=30, check=False)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return None
    return exe if b"libx264" in listed.stdout else None


class _VideoAbortedError(Exception):
    """Ends the temporary file's :func:`atomic_path` block of an aborted video."""


class VideoWriter:
    """An mp4 encoder fed one RGB frame at a time; only the encoder's own buffer is held.

    Frames go down a pipe to ffmpeg (H.264, ``yuv420p``, odd sizes padded to even) as they
    are appended, or to OpenCV's ``mp4v`` writer when no ffmpeg with libx264 is found. The
    file is written under a temporary name beside ``path`` and renamed to ``path`` by
    :meth:`close`: a failed or interrupted render (an exception in the ``with`` block,
    :meth:`abort`, a killed process) leaves nothing under ``path``.

    Use as a context manager::

        with VideoWriter("out.mp4", fps=30) as video:
            for frame in frames:
                video.append(frame)
        video.codec  # "h264" or "mp4v"

    Args:
        path: The mp4 file.
        fps: Frame rate (Hz), > 0.

    Attributes:
        path: The mp4 file.
        fps: Frame rate (Hz).
        frames: Frames appended so far.
        codec: ``"h264"`` or ``"mp4v"`` once the first frame chose the encoder, else None.
        aborted: Whether :meth:`abort` ended the writer (nothing was written).

    Raises:
        ValueError: If ``fps`` is not positive.
    """

    def __init__(self, path: str | os.PathLike, fps: float) -> None:
        if not fps > 0:
            raise ValueError(f"fps must be positive, got {fps}")
        self.path = Path(path)
        self.fps = float(fps)
        self.frames = 0
        self.codec: str | None = None
        self.aborted = False
        self._size: tuple[int, int] | None = None
        self._proc: subprocess.Popen | None = None
        self._log: IO[bytes] | None = None
        self._cv2_writer: Any = None
        self._stack = contextlib.ExitStack()
        self._tmp = self._stack.enter_context(atomic_path(self.path))

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    @property
    def size(self) -> tuple[int, int] | None:
        """Frame size ``(width, height)`` in pixels (None before the first frame)."""
        return self._size

    def _start(self, w: int, h: int) -> None:
        exe = _h264_ffmpeg()
        if exe is None:
            import cv2

            self.codec = "mp4v"
            fourcc = cv2.VideoWriter_fourcc(*"mp4v")
            self._cv2_writer = cv2.VideoWriter(str(self._tmp), fourcc, self.fps, (w, h))
            if not self._cv2_writer.isOpened():
                raise OSError(f"OpenCV cannot write an mp4v video to {self.path}")
            return
        self.codec = "h264"
        cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"]
        cmd += ["-s", f"{w}x{h}", "-r", f"{self.fps:g}", "-i", "-", "-an", "-vcodec", "libx264"]
        cmd += ["-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", str(self._tmp)]
        # NOTE: ffmpeg's messages go to a file: a pipe nobody reads could fill and block it.
        self._log = tempfile.TemporaryFile()
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                      stderr=self._log)  # fmt: skip

    def _ffmpeg_said(self) -> str:
        if self._log is None:
            return ""
        self._log.seek(0)
        return self._log.read().decode(errors="replace").strip()

    def append(self, frame: np.ndarray) -> None:
        """Encode one frame.

        Args:
            frame: ``(H, W, 3)`` uint8 RGB, the size of the first frame.

        Raises:
            ValueError: A frame of another shape or dtype (nothing is written then, once
                the writer is left or aborted).
            OSError: The encoder stopped (its message is included).
        """
        frame = np.asarray(frame)
        if self._size is None:
            if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
                raise ValueError(
                    f"frames must be (H, W, 3) uint8, got {frame.shape} {frame.dtype} "
                    f"for {self.path}"
                )
            self._size = (frame.shape[1], frame.shape[0])
            self._start(*self._size)
        w, h = self._size
        if frame.shape != (h, w, 3) or frame.dtype != np.uint8:
            raise ValueError(
                f"frames must all be (H, W, 3) uint8 of the same size: frame {self.frames} "
                f"is {frame.shape} {frame.dtype}, the first was {(h, w, 3)} uint8 ({self.path})"
            )
        if self._cv2_writer is not None:
            self._cv2_writer.write(np.ascontiguousarray(frame[:, :, ::-1]))
        else:
            try:
                self._proc.stdin.write(np.ascontiguousarray(frame).tobytes())
            except OSError as exc:  # a broken pipe: ffmpeg has exited
                self._proc.wait()
                raise OSError(
                    f"ffmpeg stopped while writing {self.path} at frame {self.frames}: "
                    f"{self._ffmpeg_said() or exc}"
                ) from exc
        self.frames += 1

    def close(self) -> str:
        """Finish the file and rename it to :attr:`path`; returns the codec.

        Raises:
            ValueError: If no frame was appended (nothing is written).
            OSError: The encoder failed (nothing is written; its message is included).
            RuntimeError: The writer was aborted.
        """
        if self._stack is None:
            if self.aborted:
                raise RuntimeError(f"video {self.path} was aborted; nothing was written")
            return self.codec
        try:
            if self.frames == 0:
                raise ValueError(f"no frames to write to {self.path}")
            if self._cv2_writer is not None:
                self._cv2_writer.release()
                self._cv2_writer = None
            else:
                try:
                    self._proc.stdin.close()
                except OSError:  # a broken pipe: ffmpeg has exited, its code says why
                    pass
                rc = self._proc.wait()
                if rc != 0:
                    raise OSError(
                        f"ffmpeg failed ({rc}) writing {self.path}: {self._ffmpeg_said()}"
                    )
            if os.path.getsize(self._tmp) == 0:
                raise OSError(f"the {self.codec} encoder wrote an empty file for {self.path}")
        except BaseException:
            self.abort()
            raise
        stack, self._stack = self._stack, None
        self._close_log()
        stack.close()
        return self.codec

    def abort(self) -> None:
        """Stop encoding and remove the temporary file; :attr:`path` is left as it was."""
        if self._proc is not None:
            if self._proc.poll() is None:
                self._proc.kill()
            with contextlib.suppress(OSError):
                self._proc.stdin.close()
            self._proc.wait()
        if self._cv2_writer is not None:
            self._cv2_writer.release()
            self._cv2_writer = None
        self._close_log()
        if self._stack is not None:
            stack, self._stack = self._stack, None
            self.aborted = True
            # atomic_path removes its temporary file when its block ends in an exception.
            exc = _VideoAbortedError(f"video {self.path} aborted")
            stack.__exit__(type(exc), exc, None)

    def _close_log(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


def write_video(frames: Iterable[np.ndarray], path: str | os.PathLike, fps: float) -> str:
    """Write RGB frames as an mp4 through :class:`VideoWriter`; returns the codec.

    ``frames`` may be a generator: each frame is encoded as it comes, none is kept.

    Raises:
        ValueError: If there are no frames or they are not (H, W, 3) uint8 of one size.
    """
    with VideoWriter(path, fps) as video:
        for frame in frames:
            video.append(frame)
    return video.codec


def write_png(frame: np.ndarray, path: str | os.PathLike) -> None:
    """Write one RGB frame as PNG (atomically)."""
    import cv2

    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), np.ascontiguousarray(frame[:, :, ::-1])):
            raise OSError(f"could not write {path}")
