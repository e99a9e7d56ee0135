"""The shipped hand-object policy folder: complete, self-contained, acting."""

from __future__ import annotations

import hashlib
import json

from hoi_agents.hierarchical.rollout import SHIPPED_POLICY, HOIPolicy, rollout


def test_shipped_policy_carries_its_priors():
    info = json.loads((SHIPPED_POLICY / "priors.json").read_text())
    for kind in ("body", "hand"):
        data = (SHIPPED_POLICY / "priors" / f"{kind}.zip").read_bytes()
        assert hashlib.sha256(data).hexdigest() == info[f"{kind}_prior"]["sha256"]


def test_shipped_policy_acts():
    pol = HOIPolicy()
    assert pol.config.kind == "hoi" and pol.config.body_prior == "priors/body.zip"
    env = pol.make_env(object_name="sphere")
    try:
        assert pol.model.action_space.shape == env.action_space.shape
        run = rollout(env, pol, 0, max_frames=4)
        assert run.n_frames >= 4 and run.qpos.shape[1] == env.unwrapped.model.nq
    finally:
        env.close()


def test_report_rows_use_the_policy_config_or_plain_joint_mode():
    from hoi_agents.hierarchical.report import row_env_config

    pol = HOIPolicy()
    # The finger blend, like the residuals, exists in latent mode only.
    pol.config = pol.config.replace(policy={"finger_blend": True})
    assert row_env_config("policy", pol) is None
    assert row_env_config("random_policy_actions", pol) is None
    base = row_env_config("zero", pol)
    assert base.action_mode == "joint" and base.residual_joints == () and not base.finger_blend
    assert base.llc_steps == pol.config.policy.llc_steps
    env = pol.make_env(base, object_name="sphere")
    try:
        assert env.action_space.shape == (105,)
    finally:
        env.close()


def test_a_loaded_policy_runs_from_the_plain_start_unless_told():
    import dataclasses

    pol = HOIPolicy()
    env_cfg = dataclasses.replace(pol.config.env, kwargs={**pol.config.env.kwargs,
                                                          "reach_start": 0.5,
                                                          "grasp_start": 0.5})  # fmt: skip
    pol.config = dataclasses.replace(pol.config, env=env_cfg)
    env = pol.make_env(object_name="sphere")
    told = pol.make_env(object_name="sphere", reach_start=0.25)
    try:
        assert env.unwrapped.reach_start == 0.0 and env.unwrapped.grasp_start == 0.0
        assert told.unwrapped.reach_start == 0.25
    finally:
        env.close()
        told.close()


def test_baseline_env_is_the_env_the_baselines_run_in():
    from hoi_agents.hierarchical.report import baseline_env

    pol = HOIPolicy()
    setting = baseline_env(pol)
    kwargs = pol.config.env.kwargs
    assert kwargs["reach_start"] == 0.3 and "pd_reference" not in kwargs
    # Evaluated from the plain start, with the body prior's PD reference.
    assert setting == {"id": pol.config.env.id,
                       "kwargs": {**kwargs, "init_distance": list(kwargs["init_distance"]),
                                  "reach_start": 0.0, "grasp_start": 0.0,
                                  "terminate_on_drop": True, "pd_reference": "standing"},
                       "task_reward": pol.config.task_reward,
                       "llc_steps": pol.config.policy.llc_steps}  # fmt: skip
    env = pol.make_env(object_name="sphere")
    try:
        assert env.unwrapped.pd_reference == "standing" and env.unwrapped.reach_start == 0.0
    finally:
        env.close()
    # What a joint-space row does not use leaves the setting as it is; the decision rate not.
    pol.config = pol.config.replace(policy={"target_guidance": False, "finger_blend": False})
    assert baseline_env(pol) == setting
    centre = {**kwargs, "pd_reference": "limits_centre"}
    pol.config = pol.config.replace(policy={"llc_steps": 1}, env={"kwargs": centre})
    other = baseline_env(pol)
    assert other["llc_steps"] == 1 and other["kwargs"]["pd_reference"] == "limits_centre"
