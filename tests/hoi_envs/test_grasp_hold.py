"""Hold checks of grasp references (hoi_envs.grasp.hold), the carry's path and loads
(hoi_envs.grasp.carry), the report over objects and the ``hold`` command line."""

from __future__ import annotations

import dataclasses
import json
import math

import mujoco
import numpy as np
import pytest

from hoi_envs.grasp import carry as gc
from hoi_envs.grasp import hold as gh
from hoi_envs.grasp import hold_library as hl
from hoi_envs.grasp.__main__ import main
from hoi_envs.grasp.cache import load_grasps
from hoi_envs.grasp.hand_sim import GRAVITY, synthesis_model
from hoi_envs.grasp.synthesis import GraspSynthesisError
from hoi_envs.grasp.verify import place_hand
from hoi_envs.util.rotations import axis_angle_to_matrix, matrix_to_quat
from smplx_assets.contact import DEFAULT_CONTACT_MODEL
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.objects.library import load_object

SHORT = gh.HoldProtocol(
    settle_s=0.1,
    static_s=0.5,
    shake_s=0.2,
    carry=gc.CarryPath(legs=(((1.0, 0.0, 0.0), 0.2),), turn_axes=((1.0, 0.0, 0.0),), rest_s=0.1),
)


@pytest.fixture(scope="module")
def box():
    return load_object("box")


@pytest.fixture(scope="module")
def sim(box):
    return synthesis_model(box, neutral_body())


@pytest.fixture(scope="module")
def ref(box):
    return load_grasps(box)[0]


def test_checks_return_finite_figures_and_restore_the_model(sim, ref):
    m = sim.model
    saved = (int(m.geom_contype[sim.plane_geom]), m.opt.gravity.copy())
    result = gh.hold_reference(sim, ref, SHORT)
    for check in gh.CHECKS:
        c = getattr(result, check)
        assert math.isfinite(c.slip_mm) and c.slip_mm >= 0
        assert math.isfinite(c.penetration_mm) and c.penetration_mm > 0  # tips press in
        assert c.held == (c.slip_mm <= 1e3 * gh.MAX_SLIP_M)
    assert (result.object_name, result.approach) == (ref.object_name, ref.approach)
    assert (int(m.geom_contype[sim.plane_geom]), *m.opt.gravity) == (saved[0], *saved[1])
    assert not sim.data.xfrc_applied.any()


def _palm_down(ref, obj):
    """``ref`` turned half a turn about the box's x axis through its centre if its palm faces
    up (the box maps onto itself; ``place_hand`` reads only the wrist pose and hinges)."""
    if (ref.wrist_rot_obj @ np.array([0.0, -1.0, 0.0]))[2] <= 0:  # palm normal (-y) not up
        return ref
    flip = np.diag([1.0, -1.0, -1.0])
    centre = np.mean(obj.bounds, axis=0)
    pos = centre + flip @ (ref.wrist_pos_obj - centre)
    return dataclasses.replace(ref, wrist_rot_obj=flip @ ref.wrist_rot_obj, wrist_pos_obj=pos)


def test_an_opened_hand_drops_the_object(sim, ref, box):
    protocol = dataclasses.replace(SHORT, static_s=1.0)
    opened = dataclasses.replace(_palm_down(ref, box), hand_qpos=np.zeros_like(ref.hand_qpos))
    dropped = gh.static_check(sim, opened, protocol)
    assert not dropped.held and dropped.slip_mm > 1e3 * gh.MAX_SLIP_M
    # The synthesised reference itself passed a 0.5 s hold when it was made.
    assert gh.static_check(sim, ref, dataclasses.replace(SHORT, static_s=0.5)).held


def test_hold_checks_reject_a_reference_of_another_object(ref):
    with pytest.raises(ValueError, match=r"'box'.*'sphere'"):
        gh.hold_checks("sphere", [ref])


def test_fingertip_depths_read_penetrating_tip_contacts(sim, ref):
    with gh.in_air(sim):
        place_hand(sim, ref)
        mujoco.mj_forward(sim.model, sim.data)
        tips = gh.fingertip_geoms(sim)
        depths = gh.fingertip_depths(sim, tips)
        c = sim.data.contact
        pen = [
            -c.dist[i]
            for i in range(sim.data.ncon)
            if c.dist[i] < 0 and np.isin(c.geom[i], tips).any()
            and np.isin(c.geom[i], sim.obj_geoms).any()
        ]  # fmt: skip
    assert len(tips) == 5
    assert 0 < len(depths) <= 5
    assert max(depths) == pytest.approx(max(pen))


# --------------------------------------------------------------------------- carry path


def _sampled(path: gc.CarryPath, dt: float = 1e-3):
    ts = np.arange(-0.1, path.duration + 0.1, dt)
    return ts, [gc.mount_motion(path, t) for t in ts]


def test_carry_path_keeps_the_speed_and_acceleration_limits():
    path = gc.CarryPath()
    ts, motions = _sampled(path)
    speed = np.array([np.linalg.norm(s.velocity) for s in motions])
    accel = np.array([np.linalg.norm(s.acceleration) for s in motions])
    assert speed.max() <= gc.CARRY_SPEED_M_S + 1e-12
    assert accel.max() <= gc.CARRY_ACCEL_M_S2 + 1e-12
    assert speed.max() > 0.99 * gc.CARRY_SPEED_M_S  # the legs reach the top speed
    omega = np.array([np.linalg.norm(s.angular_velocity) for s in motions])
    alpha = np.array([np.linalg.norm(s.angular_acceleration) for s in motions])
    assert omega.max() == pytest.approx(2 * gc.TURN_ANGLE_RAD / gc.TURN_S, rel=1e-4)
    assert alpha.max() == pytest.approx(2 * math.pi * gc.TURN_ANGLE_RAD / gc.TURN_S**2, rel=1e-4)
    # Velocity and acceleration are the derivatives of the displacement (central differences).
    pos = np.array([s.displacement for s in motions])
    vel = np.array([s.velocity for s in motions])
    dt = ts[1] - ts[0]
    assert np.abs((pos[2:] - pos[:-2]) / (2 * dt) - vel[1:-1]).max() < 1e-2
    jumps = np.abs(
        (vel[2:] - vel[:-2]) / (2 * dt) - np.array([s.acceleration for s in motions])[1:-1]
    )
    assert np.mean(jumps.max(axis=1) > 1e-6) < 0.01  # apart from the steps of the trapezoid
    # Angular velocity (mount frame) is R^T dR/dt.
    for k in range(1, len(ts) - 1, 97):
        dR = (motions[k + 1].rotation - motions[k - 1].rotation) / (2 * dt)
        W = motions[k].rotation.T @ dR
        assert np.allclose([W[2, 1], W[0, 2], W[1, 0]], motions[k].angular_velocity, atol=1e-3)


def test_carry_path_ends_moved_by_the_legs_and_turned_by_both_turns():
    path = gc.CarryPath()
    end = gc.mount_motion(path, path.duration)
    legs = sum(np.asarray(d) * n for d, n in gc.CARRY_LEGS)
    assert np.allclose(end.displacement, legs)
    assert sum(n for _, n in gc.CARRY_LEGS) == pytest.approx(1.0)
    turned = np.eye(3)
    for axis in gc.TURN_AXES:
        turned = turned @ axis_angle_to_matrix(np.asarray(axis) * gc.TURN_ANGLE_RAD)
    assert np.allclose(end.rotation, turned)
    assert not end.velocity.any() and not end.angular_velocity.any()


def test_trapezoid_profile_of_a_short_move_is_a_triangle():
    # 0.1 m < v^2 / a: the peak speed is sqrt(L a), reached at the middle.
    t_mid = math.sqrt(0.1 / 3.0)
    s, v, a = gc.trapezoid_profile(t_mid, 0.1, 1.0, 3.0)
    assert (s, v) == (pytest.approx(0.05), pytest.approx(math.sqrt(0.3)))
    assert gc.trapezoid_profile(2 * t_mid, 0.1, 1.0, 3.0) == (0.1, 0.0, 0.0)


def test_carry_path_rejects_bad_values():
    with pytest.raises(ValueError, match=r"speed.*-1"):
        gc.CarryPath(speed=-1.0)
    with pytest.raises(ValueError, match=r"legs\[0\] direction"):
        gc.CarryPath(legs=(((0.0, 0.0, 0.0), 0.3),))


def _free_body_error(sim, path, substeps: int) -> float:
    """Largest distance (m) of a free body, at rest in a world without gravity, from where it
    should be in the carried mount's frame: contacts off, timestep divided by ``substeps``."""
    m, d = sim.model, sim.data
    dt0, flags = m.opt.timestep, m.opt.disableflags
    m.opt.timestep, m.opt.disableflags = dt0 / substeps, flags | mujoco.mjtDisableBit.mjDSBL_CONTACT
    try:
        with gh.in_air(sim):
            mujoco.mj_resetData(m, d)
            d.mocap_pos[sim.mocap] = (0.3, -0.2, 0.5)
            R_m = axis_angle_to_matrix(np.array([0.4, -0.6, 0.2]))
            d.mocap_quat[sim.mocap] = matrix_to_quat(R_m)
            d.qpos[sim.obj_qpos : sim.obj_qpos + 3] = (0.2, -0.1, 0.6)  # 0.15 m from the mount
            mujoco.mj_forward(m, d)
            x0 = d.xipos[sim.obj_body].copy()
            carry = gh.CarryLoad(sim, path, gravity=np.zeros(3))
            dt, err = m.opt.timestep, 0.0
            for i in range(round(path.duration / dt)):
                carry.set_gravity((i + 0.5) * dt)
                mujoco.mj_step1(m, d)
                carry.set_wrenches()
                mujoco.mj_step2(m, d)
                motion = gc.mount_motion(path, (i + 1) * dt)
                Q = R_m @ motion.rotation @ R_m.T
                p_m = d.mocap_pos[sim.mocap]
                expected = p_m + Q.T @ (x0 - p_m - motion.displacement)
                mujoco.mj_kinematics(m, d)
                err = max(err, float(np.linalg.norm(d.xipos[sim.obj_body] - expected)))
    finally:
        m.opt.timestep, m.opt.disableflags = dt0, flags
    return err


def test_carry_loads_move_a_free_body_as_the_world_moves_relative_to_the_mount(sim):
    """The frame's loads are exact up to the first-order error of explicit wrenches: the
    body's error shrinks with the timestep (a wrong load term would leave an error)."""
    path = gc.CarryPath()
    coarse, fine = _free_body_error(sim, path, 4), _free_body_error(sim, path, 16)
    assert fine < 0.015
    assert fine < 0.35 * coarse  # first order: a quarter of the timestep, a quarter the error


def test_carry_gravity_is_the_world_gravity_minus_the_acceleration_in_the_frame():
    motion = gc.MountMotion(
        displacement=np.zeros(3),
        velocity=np.zeros(3),
        acceleration=np.array([3.0, 0.0, 0.0]),
        rotation=axis_angle_to_matrix(np.array([math.pi / 2, 0.0, 0.0])),
        angular_velocity=np.zeros(3),
        angular_acceleration=np.zeros(3),
    )
    g, wrench = gc.moving_frame_loads(
        motion, np.zeros(3), np.eye(3), np.asarray(GRAVITY), np.ones(1), np.ones((1, 3)),
        np.eye(3)[None], np.zeros((1, 3)), np.zeros((1, 3)),
    )  # fmt: skip
    # The mount rolled 90 deg about its x axis: Q^T (g - a) with Q that roll.
    assert np.allclose(g, [-3.0, -9.81, 0.0])
    assert not wrench.any()  # no rotation rate: no Euler, centrifugal or Coriolis load


# --------------------------------------------------------------------------- summary


def _check(held: bool, pen: float) -> gh.CheckResult:
    return gh.CheckResult(held=held, slip_mm=1.0 if held else 25.0, penetration_mm=pen)


def test_summary_shares_and_median_penetration():
    a = gh.HoldResult("box", "a", _check(True, 1.0), _check(True, 2.0), _check(False, 3.0))
    b = gh.HoldResult("box", "b", _check(False, math.nan), _check(True, 4.0), _check(False, 5.0))
    s = gh.summarize([a, b])
    assert (s["static_share"], s["carry_share"], s["shake_share"]) == (0.5, 1.0, 0.0)
    assert s["median_penetration_mm"] == 3.0  # median of 1..5, the NaN left out
    assert s["n_references"] == 2
    assert [r["approach"] for r in s["rows"]] == ["a", "b"]
    assert s["rows"][1]["static"] == {"held": False, "slip_mm": 25.0, "penetration_mm": None}
    empty = gh.summarize([])
    assert empty["static_share"] is None and empty["median_penetration_mm"] is None


def test_report_keeps_objects_without_references(monkeypatch, box):
    def no_grasp(obj, **kwargs):
        raise GraspSynthesisError(f"no holding grasp found for object {obj.name!r}")

    monkeypatch.setattr(hl, "load_grasps", no_grasp)
    report = hl.hold_report(hl.hold_objects([box]))
    assert report["objects_without_references"] == ["box"]
    assert report["n_references"] == 0 and report["n_objects"] == 1
    assert "no holding grasp" in report["objects"][0]["error"]


def test_library_objects_lists_named_objects_then_random(box):
    names = hl.library_objects(3)
    assert names[:5] == ["box", "cylinder", "sphere", "capsule", "mug_procedural"]
    assert [n for n in names if n.startswith("random_")] == ["random_000", "random_001",
                                                               "random_002"]  # fmt: skip
    with pytest.raises(ValueError, match="-1"):
        hl.library_objects(-1)


# --------------------------------------------------------------------------- command line


def test_cli_hold_prints_the_table_and_writes_the_summary(tmp_path, capsys):
    out = tmp_path / "sub" / "hold.json"
    assert main(["hold", "box", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    report = json.loads(out.read_text())
    assert all(row["approach"] in printed for row in report["rows"])
    assert '"static_share"' in printed
    for key in ("static_share", "carry_share", "shake_share", "median_penetration_mm"):
        assert key in report
    assert report["contact"] == DEFAULT_CONTACT_MODEL
    assert report["n_references"] == len(report["rows"]) > 0


def test_cli_hold_reports_an_object_without_grasps(monkeypatch, capsys):
    monkeypatch.setattr(hl, "load_grasps", lambda obj, **kw: (_ for _ in ()).throw(
        GraspSynthesisError("no holding grasp found")))  # fmt: skip
    assert main(["hold", "box"]) == 0
    printed = capsys.readouterr().out
    assert "no references" in printed and '"objects_without_references": [\n    "box"' in printed


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["hold", "no_such_object"], "no_such_object"),
        (["hold", "box", "--contact", "no_such_model"], "no_such_model"),
        (["hold", "--library", "--random", "-2"], "-2"),
    ],
)
def test_cli_hold_bad_input_exits_2_naming_it(argv, names, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert names in err and "error" in err


@pytest.mark.parametrize(
    "argv", [["hold"], ["hold", "box", "--library"], ["hold", "box", "--random", "3"]]
)
def test_cli_hold_needs_objects_or_library(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert "--library" in capsys.readouterr().err
