"""Scene with each default object, collision rules, the CLI, and the demo/rendering path."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from smplx_assets.__main__ import main as cli_main
from smplx_assets.humanoid.mjcf import BITS
from smplx_assets.objects.library import DEFAULT_OBJECTS, load_object
from smplx_assets.scene import SceneConfig, build_scene


def _collides(m: mujoco.MjModel, g1: int, g2: int) -> bool:
    return bool(
        (m.geom_contype[g1] & m.geom_conaffinity[g2])
        or (m.geom_contype[g2] & m.geom_conaffinity[g1])
    )


def _warnings(d: mujoco.MjData) -> int:
    return int(sum(w.number for w in d.warning))


@pytest.mark.parametrize("name", DEFAULT_OBJECTS)
def test_full_scene_with_object_is_stable(name):
    """1 s of deterministic random PD targets: no warning, finite state, object on table."""
    obj = load_object(name)
    m = build_scene(SceneConfig(object=obj))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange.T
    ctrl = np.zeros(m.nu)
    for step in range(120):
        if step % 4 == 0:
            ctrl = np.clip(ctrl + 0.05 * rng.standard_normal(m.nu), lo, hi)
        d.ctrl[:] = ctrl
        mujoco.mj_step(m, d)
    assert _warnings(d) == 0
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    obj_z = d.xpos[m.body("object").id][2]
    top = m.body_pos[m.body("table").id][2] + m.geom_size[m.geom("table_top").id][2]
    assert obj_z > top  # resting on the table, not fallen through
    assert d.qpos[2] > 0.8  # the humanoid still stands


def test_collision_rules():
    m = build_scene(SceneConfig(object=load_object("box")))
    table = m.geom("table_top").id
    floor = m.geom("floor").id
    obj = m.geom("object_col0").id
    human = [g for g in range(m.ngeom) if m.geom_contype[g] & BITS.human]
    assert human
    for g in human:
        assert not _collides(m, g, table)  # no human-table contacts (paper B.1)
        assert _collides(m, g, floor) and _collides(m, g, obj)
    fingers = [g for g in human if "right_index" in m.geom(g).name]
    palm = m.geom("right_wrist_geom0").id
    assert not _collides(m, fingers[0], palm)  # hand self-collision off in the HOI scene
    assert _collides(m, obj, table) and _collides(m, obj, floor)
    hand = build_scene(SceneConfig(variant="hand", floor=False))
    f = next(g for g in range(hand.ngeom) if "right_index1" in hand.geom(g).name)
    g = next(g for g in range(hand.ngeom) if "right_middle2" in hand.geom(g).name)
    assert _collides(hand, f, g)  # finger self-collision on for the hand prior


def test_rest_hand_has_no_self_contact():
    m = build_scene(SceneConfig(variant="hand", floor=False))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.ncon == 0


def test_object_fix_weld_holds_the_object():
    m = build_scene(SceneConfig(object=load_object("box"), table_height=1.2))
    d = mujoco.MjData(m)
    # Move the table away: a free object falls, a welded one stays.
    m.body_pos[m.body("table").id][2] = -5.0
    d.mocap_pos[0][2] = -5.0
    mujoco.mj_forward(m, d)
    z0 = d.xpos[m.body("object").id][2]
    eq = m.equality("object_fix").id
    np.testing.assert_allclose(m.eq_data[eq][3:6], d.xpos[m.body("object").id], atol=1e-6)
    d.eq_active[eq] = 1
    for _ in range(60):
        mujoco.mj_step(m, d)
    assert abs(d.xpos[m.body("object").id][2] - z0) < 0.005
    d.eq_active[m.equality("object_fix").id] = 0
    for _ in range(60):
        mujoco.mj_step(m, d)
    assert d.xpos[m.body("object").id][2] < z0 - 0.05


def test_cli_writes_models_that_compile(tmp_path, capsys):
    assert cli_main(["write", str(tmp_path), "--variant", "all", "--object", "box"]) == 0
    for variant in ("full", "body", "hand"):
        scene = tmp_path / f"scene_{variant}.xml"
        assert f'include file="hoi_humanoid_{variant}.xml"' in scene.read_text()
        m = mujoco.MjModel.from_xml_path(str(scene))
        assert m.nu == {"full": 105, "body": 57, "hand": 48}[variant]
    assert any((tmp_path / "assets").iterdir())  # object meshes copied next to the model
    assert not list(tmp_path.glob(".*"))  # no temp files left behind


def test_cli_info_and_bad_input(capsys):
    assert cli_main(["info", "--variant", "body"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["actuators"] == 57 and info["bodies"] == 37
    assert cli_main(["info", "--height", "5.0"]) == 2
    assert "height" in capsys.readouterr().err


def test_extent_error_suggests_a_scale_the_objects_cli_accepts(tmp_path, capsys):
    import re
    import shlex

    import trimesh

    from smplx_assets.__main__ import build_parser

    path = tmp_path / "box_mm.stl"
    trimesh.creation.box(extents=(80.0, 60.0, 50.0)).export(path)  # millimetres
    assert cli_main(["objects", "info", str(path)]) == 2
    err = capsys.readouterr().err
    found = re.search(r"'([^']*)' to 'python -m smplx_assets (objects info)'", err)
    assert found, err
    argv = [*found.group(2).split(), str(path), *shlex.split(found.group(1))]
    assert build_parser().parse_args(argv).scale == pytest.approx(0.1 / 80.0)
    assert cli_main(argv) == 0
    info = json.loads(capsys.readouterr().out)
    assert max(info["extents"]) == pytest.approx(0.1, rel=1e-9)


def test_video_writer_round_trip(tmp_path):
    import cv2

    from hoi_envs.util.rendering import write_png, write_video

    frames = [np.full((48, 64, 3), i * 20, np.uint8) for i in range(10)]
    codec = write_video(frames, tmp_path / "v.mp4", fps=30)
    assert codec in ("h264", "mp4v")
    cap = cv2.VideoCapture(str(tmp_path / "v.mp4"))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 10
    write_png(frames[3], tmp_path / "f.png")
    assert cv2.imread(str(tmp_path / "f.png")).shape == (48, 64, 3)
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "e.mp4", fps=30)
