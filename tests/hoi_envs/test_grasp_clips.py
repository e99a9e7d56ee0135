"""Grasp clips: the object split, the clip track, the library's grasp group, env starts."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.grasp.object_sets import (
    HELD_OUT_OBJECTS,
    PRIMITIVE_SCALES,
    ObjectSpec,
    parse_object_spec,
    training_objects,
)
from hoi_envs.motion import grasp_clips as gc

NAMES = ["box", "sphere", "mug", *(f"random_{i:03d}" for i in range(1000))]


def test_held_out_split_is_twenty_fixed_meshes_never_in_training():
    assert len(HELD_OUT_OBJECTS) == 20
    assert HELD_OUT_OBJECTS[0] == "random_980" and HELD_OUT_OBJECTS[-1] == "random_999"
    train = training_objects(NAMES, n_random=980)
    assert not {o.name for o in train} & set(HELD_OUT_OBJECTS)
    with pytest.raises(ValueError, match=r"\[0, 980\]"):
        training_objects(NAMES, n_random=981)


def test_training_objects_put_primitives_at_every_scale_then_meshes():
    train = training_objects(NAMES, n_random=3)
    boxes = [o for o in train if o.name == "box"]
    assert [o.scale for o in boxes] == list(PRIMITIVE_SCALES)
    assert [o.label for o in train[-4:]] == ["mug", "random_000", "random_001", "random_002"]


def test_object_spec_labels_round_trip_and_bad_scales_are_named():
    for spec in (ObjectSpec("box"), ObjectSpec("box", 1.25), ObjectSpec("random_012", 0.8)):
        assert parse_object_spec(spec.label) == spec
    with pytest.raises(ValueError, match="box@-1"):
        parse_object_spec("box@-1")
    with pytest.raises(ValueError, match="box@x"):
        parse_object_spec("box@x")
    assert ObjectSpec("random_990").held_out and not ObjectSpec("random_000").held_out


def test_clip_track_rests_opens_closes_in_human_time_holds_and_stays_in_range(rng):
    n = 48
    lo, hi = -np.ones(n), np.ones(n)
    rest, pre, closed = np.zeros(n), np.full(n, -0.5), np.full(n, 0.8)
    q, ph = gc.grasp_clip_qpos(rest, pre, closed, rng, lo, hi, fps=30.0)
    assert q.shape == (round(gc.GRASP_CLIP_SECONDS * 30) + 1, n)
    assert np.all(q >= lo) and np.all(q <= hi)
    assert gc.CLOSE_S[0] <= ph["close_end"] - ph["close_start"] <= gc.CLOSE_S[1]
    assert ph["open_start"] - ph["close_end"] >= gc.CLOSED_HOLD_S[0]
    assert np.allclose(q[0], rest, atol=0.1)  # jitter and tremor only
    t_pre, t_closed = round(ph["close_start"] * 30), round(ph["close_end"] * 30) + 1
    assert np.allclose(q[t_pre], pre, atol=0.1)
    assert np.allclose(q[t_closed], closed, atol=0.02)  # the closed pose is exact (+ tremor)
    # Monotone closing along the track (min-jerk between the two poses).
    seg = q[t_pre:t_closed, 0]
    assert np.all(np.diff(seg) > -0.01)


def test_clip_names_carry_the_provenance_in_file_safe_characters():
    assert gc.clip_name("box@1.25", "tripod", 1.7, 2) == "grasp_box-1.25_tripod_h170_2"


def test_held_out_objects_are_refused():
    with pytest.raises(ValueError, match="random_985"):
        gc.generate_grasp_clips([ObjectSpec("random_985")])


@pytest.fixture(scope="module")
def tiny_grasp_group(tmp_path_factory):
    """The library's grasp group built over one small object (3 hand sizes)."""
    from hoi_envs.motion import library

    mp = pytest.MonkeyPatch()
    mp.setenv(library.GRASP_OBJECTS_ENV_VAR, "sphere@0.8")
    mp.setenv("HOI_CACHE_DIR", str(tmp_path_factory.mktemp("grasp_group_cache")))
    library._INDEX.clear()
    library._CLIPS.clear()
    yield library
    library._INDEX.clear()
    library._CLIPS.clear()
    mp.undo()


def test_grasp_group_lists_clips_with_provenance_and_every_rejection(tiny_grasp_group):
    lib = tiny_grasp_group
    names = lib.list_clips(groups=(lib.GRASP_GROUP,))
    rejected = lib.grasp_clip_rejections()
    # Every reference of every hand size became a clip or a reported rejection.
    assert len(names) + len(rejected) == 4 * len(gc.GRASP_HEIGHTS_M)
    assert names, "no reference of the small sphere made a clip"
    assert not set(names) & set(lib.list_clips("hand"))  # not a default group
    for r in rejected:
        assert r["object"] == "sphere@0.8"
        assert "mm" in r["reason"] or "rad" in r["reason"]
    info = lib.clip_info(names[0])
    prov = info["provenance"]
    assert prov["object"] == "sphere@0.8" and prov["grip"] in ("power", "tripod")
    assert prov["penetration_mm"] <= gc.MAX_PENETRATION_M * 1e3
    clip = lib.load_clip(names[0])
    assert clip.category == "hand" and "sphere@0.8" in clip.source
    assert info["quality"]["limit_violations"] == 0


def test_hand_env_starts_from_grasp_clip_frames(tiny_grasp_group):
    from hoi_envs.envs.hand_prior import GRASP_START_EVERY, HandPriorEnv
    from hoi_envs.grasp.hand_poses import SYNERGY_POSES

    lib = tiny_grasp_group
    frames = sum(lib.load_clip(n).n_frames for n in lib.list_clips(groups=("grasp",)))
    env = HandPriorEnv(reference_poses="synergy+grasp")
    extra = len(env.reference_poses) - len(SYNERGY_POSES)
    assert frames // GRASP_START_EVERY <= extra <= frames // GRASP_START_EVERY + frames
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(obs))
    assert len(HandPriorEnv(reference_poses="synergy").reference_poses) == len(SYNERGY_POSES)
    with pytest.raises(ValueError, match="'grasp' is not one of"):
        HandPriorEnv(reference_poses="grasp")


def test_grasp_demo_source_adds_the_grasp_clips(tiny_grasp_group):
    from hoi_envs.motion.demo import hand_grasp_demo_source

    src = hand_grasp_demo_source("hand", 1)
    names = set(src.names)
    assert names >= set(tiny_grasp_group.list_clips(groups=("grasp",)))
    assert names >= set(tiny_grasp_group.list_clips("hand"))
    assert src.sample(4, np.random.default_rng(0)).shape == (4, 2 * 159)
    with pytest.raises(ValueError, match="hand prior only"):
        hand_grasp_demo_source("body", 1)


def test_motion_cli_lists_the_grasp_group(tiny_grasp_group, capsys):
    from hoi_envs.motion.__main__ import CLIP_GROUPS, main

    assert CLIP_GROUPS == tiny_grasp_group.ALL_GROUPS
    assert main(["list", "--group", "grasp"]) == 0
    out = capsys.readouterr().out
    assert "grasp_sphere-0.8_" in out and "hand_synergy" not in out


def test_grasp_object_set_from_the_environment(monkeypatch):
    from hoi_envs.motion import library

    monkeypatch.setenv(library.GRASP_OBJECTS_ENV_VAR, "box, mug@0.8")
    assert library.grasp_clip_objects() == [ObjectSpec("box"), ObjectSpec("mug", 0.8)]
    path_a = library._index_path(library.GRASP_GROUP)
    monkeypatch.setenv(library.GRASP_OBJECTS_ENV_VAR, "box")
    assert library._index_path(library.GRASP_GROUP) != path_a  # each set caches on its own
    for bad, message in ((" , ", "names no object"), ("box@0", "HOI_GRASP_CLIP_OBJECTS")):
        monkeypatch.setenv(library.GRASP_OBJECTS_ENV_VAR, bad)
        with pytest.raises(ValueError, match=message):
            library.grasp_clip_objects()
    monkeypatch.delenv(library.GRASP_OBJECTS_ENV_VAR)
    assert len(library.grasp_clip_objects()) == 200
