"""Grasp-reference checks on a free object (hoi_envs.grasp.verify), the shake as a load, the
synthesiser keeping references formed on the free object, and the command line."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from hoi_envs.grasp import hand_sim as hs
from hoi_envs.grasp import synthesis as gs
from hoi_envs.grasp import verify as gv
from hoi_envs.grasp.__main__ import main
from hoi_envs.grasp.cache import load_grasps
from hoi_envs.grasp.grips import grip_for
from hoi_envs.grasp.reference import save_references
from hoi_envs.util.rotations import quat_to_matrix
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.objects.library import load_object


@pytest.fixture(scope="module")
def sphere():
    return load_object("sphere")


@pytest.fixture(scope="module")
def sim(sphere):
    return hs.synthesis_model(sphere, neutral_body())


@pytest.fixture(scope="module")
def sphere_refs(sphere):
    return load_grasps(sphere)


def test_constants():
    assert (gv.LIFT_M, gv.LIFT_S, gv.HOLD_S) == (0.10, 1.0, 0.5)
    assert gv.HOLD_S == gs.GRASP_HOLD_S


def _hand_away(sim):
    mujoco.mj_resetData(sim.model, sim.data)
    sim.data.mocap_pos[sim.mocap] = (0.0, 0.0, 2.0)
    mujoco.mj_forward(sim.model, sim.data)


def test_real_table_carries_the_object_and_is_restored(sim):
    m, d = sim.model, sim.data
    saved = (int(m.geom_contype[sim.plane_geom]), int(m.body_contype[0]), m.opt.gravity.copy())
    with gv.real_table(sim):
        _hand_away(sim)
        z0 = d.xpos[sim.obj_body][2]
        for _ in range(60):
            mujoco.mj_step(m, d)
        assert abs(d.xpos[sim.obj_body][2] - z0) < 0.01  # resting on the plane, not falling
    assert (int(m.geom_contype[sim.plane_geom]), int(m.body_contype[0])) == saved[:2]
    assert np.array_equal(m.opt.gravity, saved[2])
    # Without it the plane meets the hand only: under gravity the object falls through.
    m.opt.gravity[:] = hs.GRAVITY
    _hand_away(sim)
    z0 = d.xpos[sim.obj_body][2]
    for _ in range(60):
        mujoco.mj_step(m, d)
    m.opt.gravity[:] = saved[2]
    assert z0 - d.xpos[sim.obj_body][2] > 0.5


def test_a_moved_mocap_body_drags_nothing_by_friction():
    """Why the checks lower the table instead of moving the mount (and the shake is a load)."""
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><option timestep="0.008333"/><worldbody>'
        '<body name="plate" mocap="true"><geom type="box" size="0.2 0.2 0.01"/></body>'
        '<body name="box" pos="0 0 0.03"><freejoint/>'
        '<geom type="box" size="0.02 0.02 0.02" mass="0.2"/></body></worldbody></mujoco>'
    )
    d = mujoco.MjData(m)
    for _ in range(60):
        mujoco.mj_step(m, d)
    x0 = d.xpos[2, 0]
    for i in range(120):
        d.mocap_pos[0] = (0.1 * (i + 1) * m.opt.timestep, 0.0, 0.0)
        mujoco.mj_step(m, d)
    assert d.mocap_pos[0, 0] == pytest.approx(0.1, abs=1e-3)
    assert abs(d.xpos[2, 0] - x0) < 1e-6


def test_lift_of_an_object_the_hand_keeps_and_of_one_left_on_the_table(sim):
    m, d = sim.model, sim.data
    plane_z0 = float(m.geom_pos[sim.plane_geom, 2])
    with gv.real_table(sim):
        _hand_away(sim)
        rise, slip = gv.lift(sim, step=lambda m_, d_: None)  # nothing moves: kept in the hand
        assert rise == pytest.approx(gv.LIFT_M, abs=1e-12)
        assert slip == pytest.approx(0.0, abs=1e-12)
        assert gv.LiftResult(push=0.0, rise=rise, slip=slip, contacts=5).held
        gap = d.qpos[sim.obj_qpos + 2] - plane_z0

        def rest_on_table(m_, d_):  # the object goes down with the table
            d_.qpos[sim.obj_qpos + 2] = m_.geom_pos[sim.plane_geom, 2] + gap

        rise, slip = gv.lift(sim, step=rest_on_table)
        assert rise == pytest.approx(0.0, abs=1e-9)
        assert slip == pytest.approx(gv.LIFT_M, abs=1e-9)
        assert not gv.LiftResult(push=0.0, rise=rise, slip=slip, contacts=5).held
    assert m.geom_pos[sim.plane_geom, 2] == plane_z0


def test_held_needs_both_rise_and_little_slip():
    ok = gv.LIFT_M - hs.MAX_SLIP_M
    assert gv.LiftResult(push=0.5, rise=ok, slip=hs.MAX_SLIP_M, contacts=0).held
    assert not gv.LiftResult(push=0.0, rise=ok - 1e-6, slip=0.0, contacts=9).held
    assert not gv.LiftResult(push=0.0, rise=gv.LIFT_M, slip=hs.MAX_SLIP_M + 1e-6, contacts=9).held


def test_place_hand_puts_the_wrist_at_the_reference(sim, sphere_refs):
    for ref in sphere_refs:
        gv.place_hand(sim, ref)
        d = sim.data
        p_o, R_o = sim.obj_qpos0[:3], quat_to_matrix(sim.obj_qpos0[3:])
        w = sim.hand_bodies[0]
        np.testing.assert_allclose(R_o.T @ (d.xpos[w] - p_o), ref.wrist_pos_obj, atol=1e-9)
        np.testing.assert_allclose(R_o.T @ d.xmat[w].reshape(3, 3), ref.wrist_rot_obj, atol=1e-9)
        np.testing.assert_array_equal(d.ctrl, ref.hand_qpos)


def test_synthesised_references_close_on_the_free_object(sphere, sphere_refs):
    """Step 6 of the synthesis: where any grasp forms on the free object, only those are kept."""
    checks = gv.verify_references(sphere, sphere_refs)
    assert len(checks) == len(sphere_refs) >= 1
    assert all(c.close.held for c in checks)
    assert all(f"_{c.grip}_" in c.approach for c in checks)  # each checked with its own grip
    d = checks[0].to_dict()
    assert set(d) == {"approach", "grip", "replay", "close"}
    assert set(d["close"]) == {"push", "rise", "slip", "contacts", "held"}


def test_verify_rejects_references_of_another_object(sphere_refs):
    with pytest.raises(ValueError, match=r"'sphere'.*'cylinder'"):
        gv.verify_references(load_object("cylinder"), sphere_refs)


def test_grip_for_reads_the_approach_name(sim):
    assert grip_for(sim.grips, "table_tripod_dir01_roll1_aim1").name == "tripod"
    assert grip_for(sim.grips, "free_power_dir00_roll0_aim2").name == "power"
    assert grip_for(sim.grips, "grab_s1_mug_lift").name == "power"  # no grip named: open hand


def test_hand_grips_are_the_synthesis_grips(sim):
    for a, b in zip(hs.hand_grips(neutral_body()), sim.grips, strict=True):
        assert a.name == b.name
        np.testing.assert_allclose(a.open_ctrl, b.open_ctrl, atol=1e-6)
        np.testing.assert_allclose(a.closed_ctrl, b.closed_ctrl, atol=1e-6)


def test_shake_gravity_is_the_shaken_mounts_load():
    np.testing.assert_allclose(hs.shake_gravity(0.0), hs.GRAVITY, atol=1e-12)
    w = 2.0 * math.pi * hs.SHAKE_FREQ_HZ
    quarter = 0.25 / hs.SHAKE_FREQ_HZ  # sin = 1: largest offset, acceleration -A w^2 axis
    a = hs.SHAKE_ANGLE_RAD
    tilt = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    want = tilt.T @ (np.array(hs.GRAVITY) + hs.SHAKE_AMPLITUDE_M * w * w * np.array(hs.SHAKE_AXIS))
    np.testing.assert_allclose(hs.shake_gravity(quarter), want, atol=1e-12)
    assert np.linalg.norm(hs.SHAKE_AXIS) == pytest.approx(1.0)


def test_hold_with_shake_restores_gravity(sim, sphere_refs):
    gv.place_hand(sim, sphere_refs[0])
    sim.model.opt.gravity[:] = hs.GRAVITY
    hs.hold(sim, 30, shake=True)
    np.testing.assert_array_equal(sim.model.opt.gravity, hs.GRAVITY)


def test_synthesis_keeps_only_formed_references_when_any(monkeypatch):
    formed_name = []

    def fake_close_lift(sim, ref):
        if not formed_name:
            formed_name.append(ref.approach)  # the first candidate "forms", no other
        held = ref.approach == formed_name[0]
        return gv.LiftResult(push=0.0, rise=gv.LIFT_M if held else 0.0, slip=0.0, contacts=3)

    monkeypatch.setattr(gs, "close_lift", fake_close_lift)
    refs = gs.synthesize_grasps("sphere", n_keep=4, n_directions=5)
    assert [r.approach for r in refs] == formed_name
    # None formed: every holding grasp is eligible again (ranked as before).
    monkeypatch.setattr(gs, "close_lift", lambda sim, ref: gv.LiftResult(0.0, 0.0, 1.0, 0))
    refs = gs.synthesize_grasps("sphere", n_keep=4, n_directions=5)
    assert len(refs) > 1


def test_cli_verify_prints_and_writes_json(tmp_path, capsys, sphere_refs):
    path = tmp_path / "refs.npz"
    save_references(path, sphere_refs[:1])
    out = tmp_path / "new" / "checks.json"  # the folder is created
    assert main(["verify", "sphere", "--references", str(path), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert sphere_refs[0].approach in text and "held: replay" in text
    data = json.loads(out.read_text())
    assert data["object"] == "sphere" and len(data["checks"]) == 1


def path_of(tmp_path, refs):
    path = tmp_path / "one.npz"
    save_references(path, refs[:1])
    return path


def test_cli_errors_name_the_bad_input(tmp_path, capsys, sphere_refs):
    assert main(["verify", "no_such_object"]) == 2
    assert "no_such_object" in capsys.readouterr().err
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert main(["verify", "sphere", "--references", str(bad)]) == 2
    assert str(bad) in capsys.readouterr().err
    other = tmp_path / "cyl.npz"
    save_references(other, sphere_refs[:1])
    assert main(["verify", "cylinder", "--references", str(other)]) == 2
    assert "cylinder" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["verify", "sphere", "--references", str(path_of(tmp_path, sphere_refs)),
                 "--json", str(blocker / "x.json")]) == 2  # fmt: skip
    assert str(blocker / "x.json") in capsys.readouterr().err
