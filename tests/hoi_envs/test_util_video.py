"""The streaming mp4 writer: frame count, rate and size; atomic file; bad frames."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import cv2
import numpy as np
import pytest

from hoi_envs.util.rendering import VideoWriter, write_video


def _decode(path):
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    fps = cap.get(cv2.CAP_PROP_FPS)
    cap.release()
    return frames, fps


def _frames(n, h=48, w=64):
    return [np.full((h, w, 3), 10 + 20 * k, np.uint8) for k in range(n)]


@pytest.mark.parametrize(("w", "h", "fps"), [(64, 48, 30.0), (63, 47, 15.0)])
def test_decodes_with_every_frame_at_the_rate_and_size(tmp_path, w, h, fps):
    path = tmp_path / "v.mp4"
    with VideoWriter(path, fps) as video:
        for frame in _frames(9, h, w):
            video.append(frame)
    assert video.codec in ("h264", "mp4v") and video.frames == 9 and video.size == (w, h)
    frames, got_fps = _decode(path)
    assert len(frames) == 9 and got_fps == pytest.approx(fps)
    even = (w + w % 2, h + h % 2) if video.codec == "h264" else (w, h)  # H.264 pads odd sizes
    assert frames[0].shape == (even[1], even[0], 3)
    assert frames[-1].mean() > frames[0].mean() + 100  # frames in order, not repeated
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]


def test_write_video_encodes_each_frame_before_taking_the_next(tmp_path, monkeypatch):
    appended = []
    append = VideoWriter.append
    monkeypatch.setattr(
        VideoWriter, "append", lambda self, f: (appended.append(1), append(self, f))
    )

    def frames():
        for k, frame in enumerate(_frames(6)):
            assert len(appended) == k  # every earlier frame went to the encoder already
            yield frame

    assert write_video(frames(), tmp_path / "g.mp4", fps=30) in ("h264", "mp4v")
    assert len(appended) == 6 and len(_decode(tmp_path / "g.mp4")[0]) == 6


def test_an_error_while_rendering_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "v.mp4"
    path.write_bytes(b"previous")
    with pytest.raises(KeyboardInterrupt), VideoWriter(path, 30) as video:
        for frame in _frames(4):
            video.append(frame)
        raise KeyboardInterrupt
    assert video.aborted and path.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]
    with pytest.raises(RuntimeError, match="aborted"):
        video.close()


def test_bad_frames_and_rates_are_refused_and_write_nothing(tmp_path):
    path = tmp_path / "v.mp4"
    with pytest.raises(ValueError, match="frame 2 is \\(24, 32, 3\\)"):
        write_video([*_frames(2), np.zeros((24, 32, 3), np.uint8)], path, fps=30)
    with pytest.raises(ValueError, match="uint8"):
        write_video([np.zeros((48, 64, 3))], path, fps=30)
    with pytest.raises(ValueError, match="no frames to write"):
        write_video([], path, fps=30)
    with pytest.raises(ValueError, match="fps must be positive"):
        VideoWriter(path, 0)
    assert list(tmp_path.iterdir()) == []


def test_a_killed_render_leaves_nothing_under_the_final_name(tmp_path):
    path = tmp_path / "v.mp4"
    script = textwrap.dedent(f"""
        import os, signal
        import numpy as np
        from hoi_envs.util.rendering import VideoWriter

        video = VideoWriter({str(path)!r}, 30)
        for k in range(20):
            video.append(np.full((48, 64, 3), k, np.uint8))
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], check=False, timeout=120)
    assert proc.returncode == -9
    assert not path.exists()
