"""The latent grasp test: the driver matches HandPrior-v0, and the test tells grips apart."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hoi_agents.latent_grasp import (
    DRIVERS,
    HandDriver,
    LatentGraspResult,
    grasp_shares,
    latent_grasp_test,
)
from hoi_envs.envs.hand_prior import HandPriorEnv
from hoi_envs.grasp.cache import load_grasps
from hoi_envs.grasp.hand_sim import synthesis_model
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.objects.library import load_object


@pytest.fixture(scope="module")
def box_sim():
    obj = load_object("box")
    return synthesis_model(obj, neutral_body()), load_grasps(obj)


def _set_hand(model, data, qpos_adr, dof_adr, q, v):
    data.qpos[qpos_adr] = q
    data.qvel[dof_adr] = v
    mujoco.mj_forward(model, data)


def test_driver_sees_and_acts_exactly_as_the_hand_prior_env(box_sim, rng):
    sim, _ = box_sim
    env = HandPriorEnv()
    env.reset(seed=0)
    m = env.unwrapped.model
    act_qpos = m.jnt_qposadr[m.actuator_trnid[:, 0]]
    act_dof = m.jnt_dofadr[m.actuator_trnid[:, 0]]
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    driver = HandDriver(sim, None)
    # The object far away: only the hand's state matters.
    sim.data.qpos[sim.obj_qpos : sim.obj_qpos + 3] = (5.0, 5.0, 5.0)
    for _ in range(3):
        q = rng.uniform(lo, hi)
        v = rng.normal(0.0, 2.0, m.nu)
        _set_hand(m, env.unwrapped.data, act_qpos, act_dof, q, v)
        _set_hand(sim.model, sim.data, sim.act_qpos, sim.act_dof, q, v)
        obs_env = env.unwrapped._observation()
        np.testing.assert_allclose(driver.observation(), obs_env, atol=1e-9)
        a = rng.uniform(-1.0, 1.0, m.nu)
        np.testing.assert_allclose(driver.targets(a), env.unwrapped.pd_targets(a), atol=1e-12)
    env.close()


class _ServoPrior:
    """A stand-in prior whose every latent servos the fingers to the reference's hinges."""

    latent_dim = 4
    history_len = 1

    def __init__(self, sim, goal):
        self.sim, self.goal = sim, goal
        m = sim.model
        self.half = (m.actuator_ctrlrange[:, 1] - m.actuator_ctrlrange[:, 0]) / 2
        self.centre = (m.actuator_ctrlrange[:, 1] + m.actuator_ctrlrange[:, 0]) / 2

    def __call__(self, obs, z):
        from hoi_envs.envs.base import FINGER_RESIDUAL_SCALE

        q = self.sim.data.qpos[self.sim.act_qpos]
        a = (self.goal - q) / (FINGER_RESIDUAL_SCALE * self.half)
        a[:3] = (self.goal[:3] - self.centre[:3]) / self.half[:3]
        return np.clip(a, -1.0, 1.0)

    def encode(self, transitions):
        return np.tile(np.eye(self.latent_dim)[:1], (len(transitions), 1))


def test_a_prior_that_closes_on_the_reference_lifts_and_zero_action_does_not(box_sim):
    sim, refs = box_sim
    ref = refs[0]
    res = latent_grasp_test(_ServoPrior(sim, ref.hand_qpos.copy()), sim, [ref], label="box")
    by = {r.driver: r for r in res}
    assert set(by) == set(DRIVERS)
    assert by["blend"].lifted and by["latent"].lifted and by["encoder"].lifted
    assert not by["zero"].lifted and by["zero"].contacts <= 1
    assert by["latent"].pose_error < 0.05 and by["latent"].object_name == "box"


def test_shares_are_per_driver_means():
    def row(driver, lifted):
        return LatentGraspResult("o", "a", driver, lifted, 0.1, 0.0, 3, 0.0)

    rows = [row("latent", True), row("latent", False), row("blend", True), row("blend", True)]
    s = grasp_shares(rows)
    assert s["latent_grasp_share"] == 0.5 and s["blend_grasp_share"] == 1.0
    assert s["zero_grasp_share"] is None and s["n_references"] == 2
