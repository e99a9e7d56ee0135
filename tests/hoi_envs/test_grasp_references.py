"""Which grasp references can start an episode, and FullBodyGrasp-v0 resets on user objects."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from hoi_envs.grasp.reference import (
    WRIST_TABLE_MARGIN_M,
    GraspReference,
    NoUsableReferenceError,
    usable_references,
    wrist_height_above_support,
)


def _ref(wrist_z: float, table_clear: bool, name: str = "r") -> GraspReference:
    return GraspReference(
        object_name="box", hand_qpos=np.zeros(48), hand_pose_aa=np.zeros((16, 3)),
        wrist_pos_obj=np.array([0.05, 0.0, wrist_z]), wrist_rot_obj=np.eye(3),
        joint_pos_obj=np.zeros((16, 3)), fingertip_pos_obj=np.zeros((5, 3)),
        target_contacts=np.zeros(16, dtype=bool), object_pose=np.r_[0.0, 0, 0, 1, 0, 0, 0],
        score=1.0, approach=name, table_clear=table_clear,
    )  # fmt: skip


def test_wrist_height_and_usable_references():
    bottom = -0.025  # a 5 cm box, origin at its centre
    low, mid, high = _ref(-0.022, False, "low"), _ref(0.0, False, "mid"), _ref(0.03, True, "hi")
    assert wrist_height_above_support(mid, bottom) == pytest.approx(0.025)
    # Table-clear references win when usable; otherwise every usable one is kept.
    assert usable_references([low, mid, high], bottom) == [high]
    assert usable_references([low, mid], bottom) == [mid]
    # The noise the env adds counts against the clearance.
    need = 0.02 + WRIST_TABLE_MARGIN_M
    with pytest.raises(NoUsableReferenceError, match=f"{need:.3f} m above") as err:
        usable_references([low, mid], bottom, noise=0.02, name="box")
    assert "'box'" in str(err.value)
    assert "low: +0.003 m" in str(err.value) and isinstance(err.value, ValueError)
    cleared = dataclasses.replace(mid, table_clear=True)
    assert usable_references([mid, cleared], bottom) == [cleared]


@pytest.fixture(scope="module")
def tall_box(tmp_path_factory):
    path = tmp_path_factory.mktemp("objects") / "tall_box.stl"
    trimesh.creation.box(extents=(0.06, 0.05, 0.16)).export(path)
    return str(path)


@pytest.mark.parametrize("obj", ["cylinder", "box", "tall_box"])
def test_full_body_grasp_resets_for_20_seeds(obj, tall_box):
    """The env either refuses at construction (no usable reference) or resets every seed."""
    from hoi_envs.envs.full_body_grasp import FullBodyGraspEnv
    from smplx_assets.scene import TABLE_HEIGHT

    name = tall_box if obj == "tall_box" else obj
    try:
        env = FullBodyGraspEnv(object_name=name)
    except NoUsableReferenceError as exc:  # the clear construction error, never a reset one
        assert "no usable grasp reference" in str(exc) and "grasp_references=" in str(exc)
        assert obj == "tall_box"  # the synthesiser finds usable ones for the library shapes
        return
    for seed in range(20):
        env.reset(seed=seed)
        assert env.trajectory.wrist_targets[0][2] >= TABLE_HEIGHT - 1e-9
    env.close()
