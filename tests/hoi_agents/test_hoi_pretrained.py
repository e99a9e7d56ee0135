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
    # The hoi_cpu preset's finger blend, like its residuals, exists in latent mode only.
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
                                                          "reach_start": 0.5})  # fmt: skip
    pol.config = dataclasses.replace(pol.config, env=env_cfg)
    env = pol.make_env(object_name="sphere")
    told = pol.make_env(object_name="sphere", reach_start=0.25)
    try:
        assert env.unwrapped.reach_start == 0.0
        assert told.unwrapped.reach_start == 0.25
    finally:
        env.close()
        told.close()
