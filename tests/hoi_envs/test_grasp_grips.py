"""Thumb opposition of the synthesiser's grips (hoi_envs.grasp.grips, .opposition, .hand_sim):
pad normals, the thumb's reach, every grip's thumb pad facing the fingers, the pre-shapes."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hoi_envs.grasp import candidate as cand
from hoi_envs.grasp import grips as gg
from hoi_envs.grasp import hand_sim as hs
from hoi_envs.grasp.opposition import (
    HandKinematics,
    Opposition,
    flexion_pose,
    opposition_cosine,
    pad_normal_local,
    reach_tip,
)
from smplx_assets.humanoid.actuation import JOINT_LIMITS
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import compile_model
from smplx_assets.humanoid.skeleton import FINGERTIPS, HAND_JOINTS
from smplx_assets.objects.library import load_object
from smplx_assets.scene import SceneConfig, scene_mjcf

GRIP_NAMES = ("power", "tripod", "pinch", "lateral")

OPPOSED_COS = -0.5
"""Largest cosine between the thumb pad normal and the opposed fingers' normal that counts
as opposed: the pads at least 120 deg apart. Two pads squeeze an object without slipping
when the line between the contacts lies inside both friction cones (half-angle
atan(1.2) = 50 deg at the hand's sliding friction 1.2); pads 120 deg apart are 30 deg off a
line that splits the angle, well inside; pads at right angles (cosine 0, the former tripod)
leave one of them 45 deg off at best."""

TIP_REACH_M = 0.002
"""How near the thumb tip must get to the index and middle fingertips (m)."""

REACH_FLEXION = (1.0, 1.0, 0.6)
"""Flexion (rad, joints 1-3) of the finger the thumb reaches for: a mid pinch."""

THUMB = slice(3 * hs.THUMB_BODIES[0], 3 * hs.THUMB_BODIES[-1] + 3)
"""The thumb's 9 hinges in hand actuator order."""


@pytest.fixture(scope="module")
def kin():
    cfg = SceneConfig(variant="hand", body=neutral_body(), object=None, table=False, floor=False)
    model = compile_model(scene_mjcf(cfg))
    tips = np.array([model.site(t).id for t in FINGERTIPS])
    act_qpos = model.jnt_qposadr[model.actuator_trnid[:, 0]].copy()
    return HandKinematics(model, act_qpos, model.body("right_wrist").id, tips)


@pytest.fixture(scope="module")
def grips():
    return {g.name: g for g in hs.hand_grips(neutral_body())}


def _opposition_pose(grips, name: str) -> np.ndarray:
    """Where a grip's thumb opposes the fingers: its closing targets; for the power grip
    (whose fingers close to a fist) its closing thumb with the tripod's closing fingers."""
    if name != "power":
        return grips[name].closed_ctrl
    q = grips["tripod"].closed_ctrl.copy()
    q[THUMB] = grips["power"].closed_ctrl[THUMB]
    return q


def _in_ranges(kin, ctrl) -> bool:
    lo, hi = kin.model.actuator_ctrlrange.T
    return bool(np.all((ctrl >= lo - 1e-9) & (ctrl <= hi + 1e-9)))


def test_grips_are_named_in_order(grips):
    assert tuple(grips) == GRIP_NAMES  # power first: the grip of references naming none
    for name in GRIP_NAMES:
        assert gg.grip_for(tuple(grips.values()), f"table_{name}_dir00_roll0_aim0").name == name
    assert tuple(s.name for s in gg.OPPOSED_GRIPS) == GRIP_NAMES[1:]
    with pytest.raises(KeyError, match=r"'hook'.*tripod"):
        gg.opposed_spec("hook")


def test_opposition_rejects_bad_fingers():
    with pytest.raises(ValueError, match=r"index.*got \('thumb',\)"):
        Opposition(("thumb",))
    with pytest.raises(ValueError, match="one finger"):
        Opposition(("index", "middle"), "side")
    with pytest.raises(ValueError, match="surface"):
        Opposition(("index",), "nail")


def test_pad_normals_face_the_way_flexion_moves_the_tip(kin):
    """The pad (module docstring of hoi_envs.grasp.opposition) is the side of the distal
    phalanx that flexing its joint moves forward; it is orthogonal to the segment."""
    m = kin.model
    kin.set(np.zeros(m.nu))
    np.testing.assert_allclose(kin.pad_normal("index"), (0.0, -1.0, 0.0), atol=1e-12)
    for finger in ("thumb", "index", "middle", "ring", "pinky"):
        site = m.site(f"right_{finger}_tip").id
        assert abs(pad_normal_local(m, site) @ m.site_pos[site]) < 1e-12
        hinges = ("x", "z") if finger == "thumb" else ("z",)  # flexion (actuation docstring)
        kin.set(np.zeros(m.nu))
        t0, n = kin.tip(finger), kin.pad_normal(finger)
        kin.set(flexion_pose(kin, {f"right_{finger}3_{h}": 0.01 for h in hinges}))
        v = kin.tip(finger) - t0
        assert v @ n > 0.9 * np.linalg.norm(v), finger


@pytest.mark.parametrize("finger", ["index", "middle"])
def test_thumb_tip_reaches_the_fingertip(kin, finger):
    """Kinematically the thumb tip can touch the index and the middle fingertip."""
    flexed = {f"right_{finger}{k}_z": a for k, a in zip((1, 2, 3), REACH_FLEXION)}
    ctrl, dist = reach_tip(kin, finger, flexion_pose(kin, flexed))
    assert dist < TIP_REACH_M
    assert _in_ranges(kin, ctrl)
    kin.set(ctrl)
    assert np.linalg.norm(kin.tip("thumb") - kin.tip(finger)) == pytest.approx(dist)


@pytest.mark.parametrize("name", GRIP_NAMES)
def test_grip_thumb_pad_opposes_the_fingers(kin, grips, name):
    """At the closing targets the thumb pad faces the finger pads (or the index's side) and
    the thumb tip is in front of the palm on its radial side, not across the palm."""
    grip = grips[name]
    q = _opposition_pose(grips, name)
    assert opposition_cosine(kin, q, grip.opposition) < OPPOSED_COS
    kin.set(grip.closed_ctrl)
    tip = kin.tip("thumb")
    assert tip[1] < kin.palm_limit_y  # on the palm side, clear of the palm face
    assert tip[2] > kin.model.body("right_middle1").pos[2]  # not over the palm's ulnar half


def test_former_flexed_thumb_swept_across_the_palm(kin, grips):
    """The check above rejects the former closed thumb (every thumb hinge flexed to its upper
    x and z limit): its pad is at right angles to the finger pads, its tip over the palm."""
    q = grips["tripod"].closed_ctrl.copy()
    for k, joint in enumerate(("right_thumb1", "right_thumb2", "right_thumb3")):
        (_, x_hi), _, (_, z_hi) = JOINT_LIMITS[joint]
        q[THUMB.start + 3 * k : THUMB.start + 3 * k + 3] = (x_hi, 0.0, z_hi)
    assert opposition_cosine(kin, q, grips["tripod"].opposition) > OPPOSED_COS
    kin.set(q)
    assert kin.tip("thumb")[2] < kin.model.body("right_middle1").pos[2]


@pytest.mark.parametrize("name", GRIP_NAMES[1:])
def test_opposed_pre_shape_opens_with_the_pads_facing(kin, grips, name):
    """The pre-shape holds thumb and target about the grip's aperture apart, and the pads
    face each other all the way from the pre-shape to the closing targets."""
    spec, grip = gg.opposed_spec(name), grips[name]
    opp = grip.opposition

    def gap(ctrl):
        kin.set(ctrl)
        return float(np.linalg.norm(kin.target(opp)[0] - kin.tip("thumb")))

    assert spec.gap <= gap(grip.closed_ctrl) <= spec.gap + 0.015
    assert abs(gap(grip.open_ctrl) - spec.aperture) < 0.015
    assert gap(grip.open_ctrl) > gap(grip.closed_ctrl) + 0.02
    for a in np.linspace(0.0, 1.0, 6):
        ctrl = grip.open_ctrl + a * (grip.closed_ctrl - grip.open_ctrl)
        assert opposition_cosine(kin, ctrl, opp) < OPPOSED_COS, a
    for ctrl in (grip.open_ctrl, grip.closed_ctrl):
        assert _in_ranges(kin, ctrl)
        np.testing.assert_array_equal(ctrl[:3], 0.0)  # the wrist hinges are not the grip's


def test_closed_pose_thumb_is_the_tripods(grips):
    """CLOSED_POSE (the power grip's closing targets) holds the tripod's solved thumb."""
    for k, joint in enumerate(HAND_JOINTS[1:], start=1):
        want = hs.OPPOSED_THUMB.get(joint, (0.0, 0.0, JOINT_LIMITS[joint][2][1]))
        assert hs.CLOSED_POSE[joint] == want
        np.testing.assert_allclose(grips["power"].closed_ctrl[3 * k : 3 * k + 3], want)
    np.testing.assert_allclose(
        grips["power"].closed_ctrl[THUMB], grips["tripod"].closed_ctrl[THUMB], atol=0.01
    )


def _contact_cosine(sim) -> float:
    """Cosine between the mean push on the object of the thumb's contacts and of the other
    fingers' contacts (each contact's normal, turned to point from the hand into the object)."""
    m, d = sim.model, sim.data
    pushes: dict[bool, list[np.ndarray]] = {True: [], False: []}
    for c in d.contact[: d.ncon]:
        b1, b2 = m.geom_bodyid[c.geom[0]], m.geom_bodyid[c.geom[1]]
        if b2 == sim.obj_body and b1 in sim.hand_bodies:
            hand, push = b1, c.frame[:3]
        elif b1 == sim.obj_body and b2 in sim.hand_bodies:
            hand, push = b2, -c.frame[:3]
        else:
            continue
        joint = HAND_JOINTS[list(sim.hand_bodies).index(hand)]
        if joint != "right_wrist":
            pushes["thumb" in joint].append(push)
    thumb, fingers = np.mean(pushes[True], axis=0), np.mean(pushes[False], axis=0)
    return float(thumb @ fingers / np.linalg.norm(thumb) / np.linalg.norm(fingers))


@pytest.mark.parametrize("name", ["tripod", "pinch"])
def test_thumb_opposes_the_fingers_at_contact(name):
    """Closed on the pinned cylinder from the side (fingers horizontal), the thumb presses
    the object against the fingers: their contact normals oppose."""
    sim = hs.synthesis_model(load_object("cylinder"), neutral_body())
    grip = gg.grip_for(sim.grips, f"table_{name}_")
    d_app = np.array([1.0, 0.0, 0.0])
    R = cand._hand_orientation(d_app, math.pi / 2)
    for aim in range(len(grip.aim_points)):
        cand._reset(sim, sim.centre + d_app, R, grip)
        mount = cand._start_pose(sim, d_app, R, grip, aim) - cand.APPROACH_START_M * d_app
        cand._reset(sim, mount, R, grip, table=False)
        hs.close_fingers(sim, grip)
        mujoco.mj_forward(sim.model, sim.data)
        touching = hs.contact_bodies(sim)
        assert touching[hs.THUMB_BODIES].any() and touching[1:13].any()
        assert _contact_cosine(sim) < OPPOSED_COS
