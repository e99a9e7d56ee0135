"""The humanoid model: counts, names, order, mass, PD tracking, stability."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smplx_assets.humanoid.actuation import GAIN_GROUPS, JOINT_GROUP, JOINT_LIMITS, hinge_order
from smplx_assets.humanoid.body import BODY_DENSITY, DEFAULT_HEIGHT, neutral_body
from smplx_assets.humanoid.mjcf import (
    PHYSICS_TIMESTEP,
    VARIANTS,
    actuator_names,
    build_humanoid,
    humanoid_mjcf,
    to_xml,
)
from smplx_assets.humanoid.pose import PoseConverter
from smplx_assets.humanoid.skeleton import (
    ACTUATED_BODY_JOINTS,
    HAND_JOINTS,
    HUMANOID_JOINTS,
    HUMANOID_PARENTS,
    N_ACTUATORS,
    N_BODY_DOF,
    N_HAND_DOF,
    SMPLX_JOINT_NAMES,
    SMPLX_PARENTS,
)
from smplx_assets.scene import SceneConfig, build_scene


@pytest.fixture(scope="module")
def body():
    return neutral_body()


@pytest.fixture(scope="module")
def full(body):
    return build_humanoid(body, "full")


def warnings_of(data: mujoco.MjData) -> list[str]:
    return [
        mujoco.mjtWarning(i).name for i in range(len(data.warning)) if data.warning[i].number > 0
    ]


def test_smplx_vocabulary():
    assert len(SMPLX_JOINT_NAMES) == 55 and len(SMPLX_PARENTS) == 55
    assert SMPLX_JOINT_NAMES[21] == "right_wrist" and SMPLX_JOINT_NAMES[40] == "right_index1"
    assert SMPLX_PARENTS[SMPLX_JOINT_NAMES.index("right_elbow")] == SMPLX_JOINT_NAMES.index(
        "right_shoulder"
    )
    assert SMPLX_PARENTS[SMPLX_JOINT_NAMES.index("right_thumb1")] == 21
    assert len(HUMANOID_JOINTS) == 37
    assert "left_wrist" in HUMANOID_JOINTS and "left_index1" not in HUMANOID_JOINTS
    for name, parent in zip(HUMANOID_JOINTS, HUMANOID_PARENTS):
        if parent >= 0:
            smplx_parent = SMPLX_JOINT_NAMES[SMPLX_PARENTS[SMPLX_JOINT_NAMES.index(name)]]
            assert HUMANOID_JOINTS[parent] == smplx_parent


def test_counts_match_the_paper(full):
    assert (N_BODY_DOF, N_HAND_DOF, N_ACTUATORS) == (57, 48, 105)
    assert len(ACTUATED_BODY_JOINTS) == 19 and len(HAND_JOINTS) == 16
    assert "left_wrist" not in ACTUATED_BODY_JOINTS and "right_wrist" not in ACTUATED_BODY_JOINTS
    names = [mujoco.mj_id2name(full, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(full.nbody)]
    assert names[1:] == list(HUMANOID_JOINTS) or set(names[1:]) == set(HUMANOID_JOINTS)
    assert full.nu == 105
    assert full.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert full.opt.timestep == pytest.approx(1 / 120) == PHYSICS_TIMESTEP


@pytest.mark.parametrize(
    ("variant", "n_bodies", "n_act"), [("full", 37, 105), ("body", 37, 57), ("hand", 16, 48)]
)
def test_variant_counts(body, variant, n_bodies, n_act):
    m = build_humanoid(body, variant)
    humanoid = [
        i
        for i in range(m.nbody)
        if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) in HUMANOID_JOINTS
    ]
    assert len(humanoid) == n_bodies
    assert m.nu == n_act
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)] == list(
        actuator_names(variant)
    )


def test_actuator_order_and_targets(full):
    """Actuator k drives the hinge it is named after; ctrlrange equals the joint range."""
    for k in range(full.nu):
        jid = full.actuator_trnid[k, 0]
        assert mujoco.mj_id2name(full, mujoco.mjtObj.mjOBJ_JOINT, jid) == mujoco.mj_id2name(
            full, mujoco.mjtObj.mjOBJ_ACTUATOR, k
        )
        np.testing.assert_allclose(full.actuator_ctrlrange[k], full.jnt_range[jid])
    assert actuator_names("full")[:3] == ("left_hip_x", "left_hip_y", "left_hip_z")
    assert actuator_names("full")[57] == "right_wrist_x"


def test_gains_from_the_group_table(full):
    for k in range(full.nu):
        name = mujoco.mj_id2name(full, mujoco.mjtObj.mjOBJ_ACTUATOR, k)
        group = GAIN_GROUPS[JOINT_GROUP[name[:-2]]]
        assert full.actuator_gainprm[k, 0] == pytest.approx(group.kp)
        assert full.actuator_biasprm[k, 2] == 0.0  # D term is joint damping (see actuation)
        assert full.dof_damping[full.jnt_dofadr[full.actuator_trnid[k, 0]]] == pytest.approx(
            group.kd
        )
        assert full.actuator_forcerange[k, 1] == pytest.approx(group.force_limit)


def test_joint_limits_from_the_table_in_radians(full):
    for joint, axes in JOINT_LIMITS.items():
        for axis, (lo, hi) in zip("xyz", axes):
            jid = full.joint(f"{joint}_{axis}").id
            np.testing.assert_allclose(full.jnt_range[jid], [lo, hi])
    # The MJCF default angle unit is degrees: a range of +-1.5 would be +-1.5 deg.
    assert 'angle="radian"' in to_xml(humanoid_mjcf(neutral_body(), "full"))


def test_mass_plausible_for_height(body, full):
    total = body.total_mass()
    assert 55.0 < total < 80.0  # 50th-percentile adult at 1.70 m is ~60-70 kg
    assert full.body_subtreemass[0] == pytest.approx(total, rel=1e-6)
    masses = body.segment_masses()
    assert masses["left_hip"] > masses["left_knee"] > masses["left_ankle"]
    assert 0.002 < (masses["right_wrist"] + sum(masses[j] for j in HAND_JOINTS[1:])) / total < 0.012
    assert body.density == BODY_DENSITY
    tall, short = neutral_body(1.9), neutral_body(1.5)
    assert short.total_mass() < total < tall.total_mass()
    head = body.position("head")[1] + 0.061 * DEFAULT_HEIGHT + 0.058 * DEFAULT_HEIGHT
    assert head == pytest.approx(DEFAULT_HEIGHT, abs=0.05)


@pytest.mark.parametrize("height", [0.2, 3.0, float("nan")])
def test_bad_height(height):
    with pytest.raises(ValueError, match="height"):
        neutral_body(height)


def test_pd_reaches_random_targets_with_root_welded(body):
    """Root welded (no free joint), gravity on: PD tracks in-limit targets within 1 s."""
    root = humanoid_mjcf(body, "full")
    pelvis = root.find("worldbody/body")
    pelvis.remove(pelvis.find("freejoint"))
    m = mujoco.MjModel.from_xml_string(to_xml(root))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    lo, hi = m.actuator_ctrlrange.T
    target = lo + (hi - lo) * rng.uniform(0.25, 0.75, m.nu)
    d.ctrl[:] = target
    for _ in range(120):
        mujoco.mj_step(m, d)
    qadr = m.jnt_qposadr[m.actuator_trnid[:, 0]]
    err = d.qpos[qadr] - target
    body_err = np.sqrt(np.mean(err[:57] ** 2))
    hand_err = np.sqrt(np.mean(err[57:] ** 2))
    assert body_err < 0.05, body_err
    assert hand_err < 0.1, hand_err


@pytest.mark.parametrize("variant", VARIANTS)
def test_random_control_is_stable(body, variant):
    m = build_scene(SceneConfig(variant=variant, body=body, floor=variant != "hand"))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(2)
    lo, hi = m.actuator_ctrlrange.T
    for step in range(120):
        if step % 4 == 0:
            d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    assert warnings_of(d) == []


def test_standing_pose_holds_under_pd(body):
    m = build_scene(SceneConfig(variant="full", body=body))
    d = mujoco.MjData(m)
    for _ in range(240):
        mujoco.mj_step(m, d)
    assert d.qpos[2] > 0.9


def test_rest_feet_on_ground(body):
    """At rest the soles touch the floor and nothing else does or penetrates."""
    m = build_scene(SceneConfig(variant="full", body=body))
    d = mujoco.MjData(m)
    m.geom_margin[:] = 0.002  # report near-contacts too
    mujoco.mj_forward(m, d)
    touching = set()
    for c in d.contact[: d.ncon]:
        g = c.geom2 if c.geom1 == m.geom("floor").id else c.geom1
        touching.add(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]))
        assert c.dist > -1e-4
    assert touching == {"left_ankle", "right_ankle", "left_foot", "right_foot"}


def _fk_world_rotations(params, body_pose_joints):
    """World rotations of every joint from SMPL-X parameters by composing local rotations."""
    rots = {"pelvis": Rotation.from_rotvec(params["global_orient"])}
    local = dict(zip(body_pose_joints, params["body_pose"]))
    from smplx_assets.humanoid.skeleton import RIGHT_HAND_FINGER_JOINTS

    local.update(zip(RIGHT_HAND_FINGER_JOINTS, params["right_hand_pose"]))
    for name, parent in zip(HUMANOID_JOINTS[1:], HUMANOID_PARENTS[1:]):
        rots[name] = rots[HUMANOID_JOINTS[parent]] * Rotation.from_rotvec(local[name])
    return rots


def test_smplx_parameters_match_forward_kinematics(body, full):
    """Hinge angles are SMPL-X local rotations: composing them reproduces MuJoCo's xmat."""
    from smplx_assets.humanoid.skeleton import SMPLX_BODY_POSE_JOINTS

    rng = np.random.default_rng(3)
    d = mujoco.MjData(full)
    for j in range(full.njnt):
        if full.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            lo, hi = full.jnt_range[j]
            d.qpos[full.jnt_qposadr[j]] = rng.uniform(lo, hi)
    d.qpos[3:7] = Rotation.random(random_state=4).as_quat()[[3, 0, 1, 2]]
    mujoco.mj_forward(full, d)
    conv = PoseConverter(full, body.smplx_pelvis)
    params = conv.to_smplx(d.qpos)
    rots = _fk_world_rotations(params, SMPLX_BODY_POSE_JOINTS)
    for name in HUMANOID_JOINTS:
        np.testing.assert_allclose(
            rots[name].as_matrix(), d.xmat[full.body(name).id].reshape(3, 3), atol=1e-9
        )
    np.testing.assert_allclose(params["transl"] + body.smplx_pelvis, d.qpos[:3])


@pytest.mark.parametrize("variant", VARIANTS)
def test_qpos_smplx_round_trip(body, variant):
    m = build_humanoid(body, variant)
    conv = PoseConverter(m, body.smplx_pelvis)
    rng = np.random.default_rng(5)
    q = np.tile(m.qpos0, (20, 1))
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            lo, hi = m.jnt_range[j]
            q[:, m.jnt_qposadr[j]] = rng.uniform(lo, hi, 20)
    if variant != "hand":
        q[:, :3] = rng.normal(size=(20, 3))
        q[:, 3:7] = Rotation.random(20, random_state=6).as_quat()[:, [3, 0, 1, 2]]
    back = conv.from_smplx(conv.to_smplx(q))
    hinge = np.ones(m.nq, bool)
    if variant != "hand":
        hinge[3:7] = False
        dots = np.abs(np.sum(back[:, 3:7] * q[:, 3:7], axis=1))
        np.testing.assert_allclose(dots, 1.0, atol=1e-12)  # same rotation (q or -q)
    np.testing.assert_allclose(back[:, hinge], q[:, hinge], atol=1e-9)


def test_smplx_to_qpos_rejects_bad_input(full, body):
    conv = PoseConverter(full, body.smplx_pelvis)
    with pytest.raises(ValueError, match="body_pose"):
        conv.from_smplx({"body_pose": np.zeros((20, 3))})
    with pytest.raises(ValueError, match="unknown"):
        conv.from_smplx({"left_hand_pose": np.zeros((15, 3))})
    with pytest.raises(ValueError, match="non-finite"):
        conv.from_smplx({"transl": np.array([0, np.nan, 0])})
    with pytest.raises(ValueError, match="qpos"):
        conv.to_smplx(np.zeros(3))


def test_hinge_order_keeps_middle_angle_unique():
    for joint, axes in JOINT_LIMITS.items():
        middle = "xyz".index(hinge_order(joint)[1])
        assert max(abs(v) for v in axes[middle]) < np.pi / 2
