import json

import cv2
import numpy as np
import pytest
from bad_motion_files import BAD_KINDS, write_bad_file

from hoi_agents.cli.render import active_targets, main
from hoi_envs.motion.export import record_from_qpos, save_smplx_npz
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.objects.library import load_object
from smplx_assets.scene import SceneConfig, build_scene

N = 10


def _frames(path):
    cap = cv2.VideoCapture(str(path))
    count, first = 0, None
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        first = frame if first is None else first
        count += 1
    cap.release()
    return count, first


@pytest.fixture(scope="module")
def motion(tmp_path_factory):
    body = neutral_body()
    m = build_scene(SceneConfig(variant="full", body=body, object=load_object("box")))
    q = np.tile(m.qpos0, (N, 1))
    q[:, 0] += np.linspace(0.0, 0.2, N)
    rec = record_from_qpos(q, m, body.smplx_pelvis, 30.0, object_name="box",
                           phase=np.linspace(0.0, 1.0, N),
                           wrist_targets=np.array([[0.0, -0.6, 1.0], [0.2, -0.6, 1.1]]),
                           wrist_target_frames=np.array([0, 5]))  # fmt: skip
    return save_smplx_npz(tmp_path_factory.mktemp("m") / "motion.npz", rec), rec


@pytest.mark.parametrize("overlay", [False, True])
def test_render_motion_writes_mp4_with_all_frames(tmp_path, motion, overlay, capsys):
    path, _ = motion
    out = tmp_path / "v.mp4"
    argv = ["--motion", str(path), "--out", str(out), "--width", "96", "--height", "72"]
    assert main(argv + (["--overlay"] if overlay else [])) == 0
    summary = json.loads(capsys.readouterr().out)
    count, first = _frames(out)
    assert count == N == summary["frames"] and summary["fps"] == 30.0
    assert first.shape == (72, 96, 3) and first.std() > 5  # not a blank frame


def test_overlay_changes_pixels(tmp_path, motion):
    path, _ = motion
    plain, over = tmp_path / "a.mp4", tmp_path / "b.mp4"
    base = ["--motion", str(path), "--width", "96", "--height", "72", "--fps", "15"]
    assert main([*base, "--out", str(plain)]) == 0
    assert main([*base, "--out", str(over), "--overlay"]) == 0
    a, b = _frames(plain)[1], _frames(over)[1]
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 1.0


def test_active_targets(motion):
    _, rec = motion
    np.testing.assert_array_equal(active_targets(rec), [0] * 5 + [1] * 5)


def test_bad_arguments(tmp_path, motion, capsys):
    path, _ = motion
    with pytest.raises(SystemExit):
        main(["--motion", str(path), "--out", str(tmp_path / "x.mp4"), "--fps", "fast"])
    assert main(["--motion", str(tmp_path / "none.npz"), "--out", str(tmp_path / "x.mp4")]) == 2
    assert "none.npz: no such file" in capsys.readouterr().err


@pytest.mark.parametrize("kind", sorted(BAD_KINDS))
def test_bad_motion_files_exit_2_naming_the_file(tmp_path, motion, capsys, kind):
    bad = write_bad_file(kind, tmp_path, motion[0])
    out = tmp_path / "x.mp4"
    assert main(["--motion", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err
    assert str(bad) in err and BAD_KINDS[kind] in err, err
    assert not out.exists()


def test_frames_stream_to_the_encoder_as_they_are_rendered(tmp_path, motion, monkeypatch):
    """Each frame reaches the writer before the next one is rendered: no clip in memory."""
    import hoi_agents.cli.render as render_cli
    from hoi_envs.util.rendering import VideoWriter

    rendered = []

    class CountingRenderer:
        def __init__(self, renderer):
            self._renderer = renderer

        def render(self):
            rendered.append(1)
            return self._renderer.render()

        def __getattr__(self, name):
            return getattr(self._renderer, name)

    class CheckedWriter(VideoWriter):
        def append(self, frame):
            assert len(rendered) == self.frames + 1  # only the frame just rendered is pending
            super().append(frame)

    make = render_cli.make_renderer
    monkeypatch.setattr(render_cli, "make_renderer", lambda *a: CountingRenderer(make(*a)))
    monkeypatch.setattr(render_cli, "VideoWriter", CheckedWriter)
    out = tmp_path / "s.mp4"
    summary = render_cli.render_motion(motion[1], out, width=64, height=48)
    assert summary["frames"] == len(rendered) == N
    assert (summary["width"], summary["height"]) == (64, 48)
    count, first = _frames(out)
    assert count == N and first.shape == (48, 64, 3)
    assert [p.name for p in tmp_path.iterdir()] == ["s.mp4"]  # no temporary file left


def test_render_policy_rollout(tmp_path, capsys, body_prior_run):
    run_dir = body_prior_run
    out = tmp_path / "p.mp4"
    argv = ["--policy", str(run_dir), "--out", str(out), "--width", "96", "--height", "72",
            "--episode-steps", "4", "--overlay"]  # fmt: skip
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["frames"] == 5  # reset state + 4 steps
    assert _frames(out)[0] == 5


def test_render_shipped_hand_prior_folder_frames_the_hand(tmp_path, capsys):
    from hoi_agents.cli.render import HAND_CAMERA, camera_for
    from hoi_agents.training.pretrained import PRETRAINED_DIR
    from hoi_envs.util.rendering import FollowCamera, make_renderer, render_frame

    out = tmp_path / "hand.mp4"
    argv = ["--policy", str(PRETRAINED_DIR / "hand_cpu"), "--out", str(out), "--width", "96",
            "--height", "72", "--episode-steps", "2"]  # fmt: skip
    assert main(argv) == 0  # the env comes from the checkpoint: the detached hand
    assert json.loads(capsys.readouterr().out)["frames"] == 3
    import gymnasium as gym

    env = gym.make("hoi_envs:HandPrior-v0")
    env.reset(seed=0)
    model, data = env.unwrapped.model, env.unwrapped.data
    assert camera_for(model) is HAND_CAMERA
    renderer = make_renderer(model, 96, 72)
    background = render_frame(renderer, data, FollowCamera(body="hand_mount", distance=20.0))

    def hand_share(frame):
        return float(np.mean(np.abs(frame.astype(int) - background.astype(int)).sum(-1) > 30))

    # The wrist camera fills a large part of the frame with the hand; the pelvis camera's
    # default distance leaves a few pixels.
    close = hand_share(render_frame(renderer, data, HAND_CAMERA))
    far = hand_share(render_frame(renderer, data, FollowCamera(body="right_wrist")))
    assert close > 0.05 and close > 5 * far
