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
