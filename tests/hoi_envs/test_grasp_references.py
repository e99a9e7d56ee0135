"""FullBodyGrasp-v0 with synthesised references: it resets for every seed, or refuses at
construction; the synthesiser keeps references whose wrist starts above the support."""

from __future__ import annotations

import pytest
import trimesh


@pytest.fixture(scope="module")
def tall_box(tmp_path_factory):
    path = tmp_path_factory.mktemp("objects") / "tall_box.stl"
    trimesh.creation.box(extents=(0.06, 0.05, 0.16)).export(path)
    return str(path)


@pytest.mark.parametrize("obj", ["cylinder", "box", "tall_box"])
def test_full_body_grasp_resets_for_20_seeds(obj, tall_box):
    """The synthesised references are usable: the env constructs and resets every seed."""
    from hoi_envs.envs.full_body_grasp import FullBodyGraspEnv
    from smplx_assets.scene import TABLE_HEIGHT

    name = tall_box if obj == "tall_box" else obj
    env = FullBodyGraspEnv(object_name=name)
    if obj != "box":  # upright shapes with vertical sides: side grasps above the table
        assert all(r.table_clear for r in env.references)
    for seed in range(20):
        env.reset(seed=seed)
        assert env.trajectory.wrist_targets[0][2] >= TABLE_HEIGHT - 1e-9
    env.close()


@pytest.mark.parametrize("name", ["box", "cylinder"])
def test_synthesis_keeps_references_that_start_above_the_support(name):
    from hoi_envs.grasp.cache import load_grasps
    from hoi_envs.grasp.synthesis import START_CLEARANCE_M
    from smplx_assets.objects.library import load_object

    bottom = load_object(name).bounds[0][2]
    refs = load_grasps(name)
    assert refs[0].wrist_pos_obj[2] - bottom >= START_CLEARANCE_M
