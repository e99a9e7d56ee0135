"""The hand-object policy's ablation: its variant file, a tiny run of the runner, bad inputs."""

from __future__ import annotations

import inspect
import json

import pytest

from hoi_agents.cli.ablate import ablate, main
from hoi_agents.hierarchical import ablate as hoi_ablate
from hoi_agents.hierarchical.ablate import HOIAblation
from hoi_agents.training.ablation_runner import train_variant
from hoi_agents.training.ablations import Variant, load_variants, variant_config
from hoi_agents.training.checkpoint import checkpoint_timesteps, list_checkpoints
from hoi_agents.training.config_files import load_config
from hoi_agents.training.hoi_config import HOIRunConfig
from hoi_envs.envs.base import PD_REFERENCES
from hoi_envs.envs.full_body_grasp import FullBodyGraspEnv

pytestmark = pytest.mark.xdist_group("hoi_training")

VARIANTS = ["full", "single_stage", "no_target_guidance", "joint_space", "no_reach_start",
            "no_finger_blend", "no_residuals", "all_references", "early_trajectory"]  # fmt: skip
SMOKE = dict(steps=32, episodes=1, preset="smoke", objects=["sphere"])


def test_hoi_variants_build_from_the_cpu_preset():
    variants = {v.name: v for v in load_variants("hoi")}
    assert list(variants) == VARIANTS
    base = load_config("hoi_cpu")
    cfg = {n: variant_config(base, v, 1234) for n, v in variants.items()}
    assert all(isinstance(c, HOIRunConfig) and c.total_steps == 1234 for c in cfg.values())
    full = cfg["full"]
    assert full == base.replace(name="hoi_cpu_full", total_steps=1234)
    assert all(c != full.replace(name=c.name) for n, c in cfg.items() if n != "full")
    assert not cfg["single_stage"].stages.two_stage and full.stages.two_stage
    assert not cfg["no_target_guidance"].policy.target_guidance and full.policy.target_guidance
    assert cfg["no_reach_start"].env.kwargs == {**base.env.kwargs, "reach_start": 0.0}
    blend, res = cfg["no_finger_blend"].policy, cfg["no_residuals"].policy
    assert not blend.finger_blend and blend.residual_joints == base.policy.residual_joints
    assert res.residual_joints == () and res.finger_blend and base.policy.residual_joints
    joint = cfg["joint_space"]
    assert (joint.policy.action_mode, joint.policy.residual_joints, joint.policy.finger_blend) == (
        "joint", (), False)  # fmt: skip
    assert joint.policy.llc_steps == base.policy.llc_steps
    assert joint.env.kwargs == {**base.env.kwargs, "pd_reference": "standing"}
    assert (joint.ppo.log_std_init, joint.ppo.learning_rate) == (-2.9, 5e-6)
    assert base.env.kwargs["reference_reach"] == 0.05
    assert cfg["all_references"].env.kwargs == {**base.env.kwargs, "reference_reach": None}
    early = cfg["early_trajectory"].env.kwargs
    assert early == {**base.env.kwargs, "trajectory_start": "reached"}
    # Every env kwarg a variant sets is one FullBodyGrasp-v0 takes.
    accepted = inspect.signature(FullBodyGraspEnv.__init__).parameters
    for c in cfg.values():
        assert set(c.env.kwargs) <= set(accepted), c.name
    assert joint.env.kwargs["pd_reference"] in PD_REFERENCES
    # Why joint_space drops them: the preset's residuals and blend exist in latent mode only.
    bare = Variant("joint_only", "d", {"policy": {"action_mode": "joint"}}, "<test>")
    with pytest.raises(ValueError, match="residual_joints need action_mode 'latent'"):
        variant_config(base, bare, 1)


def test_hoi_ablation_writes_tables_and_skips_finished_variants(tmp_path, monkeypatch):
    out = tmp_path / "abl"
    lines: list[str] = []
    kw = dict(SMOKE, variants=["full", "joint_space"])
    result = ablate("hoi", out, log=lines.append, **kw)
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert runs == ["hoi_smoke_full-000", "hoi_smoke_joint_space-000"]
    data = json.loads((out / "ablation_hoi.json").read_text())
    assert data == json.loads(json.dumps(result)) and data["kind"] == "hoi"
    assert data["setup"] == {"preset": "hoi_smoke", "steps": 32, "objects": ["sphere"],
                             "episodes": 1}  # fmt: skip
    assert list(data["variants"]) == ["full", "joint_space"]
    for entry in data["variants"].values():
        row, report = entry["row"], entry["report"]
        assert row["steps"] == 32 and row["train_samples_per_s"] > 0
        assert 0 <= row["stage1_grasp_rate"] <= 1 and row["episode_s"] > 0
        sphere = row["per_object"]["sphere"]
        assert list(row["per_object"]) == ["sphere"] and sphere["episodes"] == 1
        assert row["episode_s"] == report["overall"]["policy"]["episode_s"]
    assert data["variants"]["joint_space"]["report"]["action_mode"] == "joint"
    # The smoke runs take the body prior's standing PD reference, which joint_space sets
    # explicitly: both evaluate the baselines in one env, so one zero/random pair.
    assert [b["name"] for b in data["baselines"]] == ["zero [full]", "random [full]"]
    assert data["variants"]["full"]["env"] == data["variants"]["joint_space"]["env"]
    zero = data["baselines"][0]
    assert zero["episode_s"] == data["variants"]["full"]["report"]["overall"]["zero"]["episode_s"]
    md = (out / "ablation_hoi.md").read_text()
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert len(table) == 1 + 2 + 2 and "| stage-1 grasp | grasp success | TTR |" in table[0]
    assert table[1].startswith("| full | ") and table[3].startswith("| zero [full] | ")
    assert "# Ablation: hand-object policy (hoi_smoke, 32 steps per variant)" in md
    assert "`--objects sphere --episodes 1`" in md and "actions on the 105 PD residuals" in md
    assert all(line.startswith("hoi ") and "trained" in line for line in lines)

    # Second call: nothing is retrained or re-scored, no new run folder, same tables.
    def fail(*args, **kwargs):
        raise AssertionError("a finished variant was retrained or re-scored")

    for name in ("run_hoi_training", "resume_hoi_training", "build_report"):
        monkeypatch.setattr(hoi_ablate, name, fail)
    lines.clear()
    again = ablate("hoi", out, log=lines.append, **kw)
    assert sorted(p.name for p in (out / "runs").iterdir()) == runs
    assert again["variants"] == result["variants"] and all("kept" in line for line in lines)
    assert (out / "ablation_hoi.md").read_text() == md
    with pytest.raises(ValueError, match=r"another setup.*choose another --out"):
        ablate("hoi", out, **{**kw, "episodes": 2})


def test_hoi_variant_resumes_a_killed_run(tmp_path):
    kind = HOIAblation(["sphere"], 1)
    cfg = variant_config(load_config("hoi_smoke"), load_variants("hoi")[0], 64)  # 2 updates
    run_dir, action = train_variant(cfg, tmp_path, kind)
    assert action == "trained"
    ckpts = list_checkpoints(run_dir)
    assert [checkpoint_timesteps(c) for c in ckpts] == [32, 64]
    ckpts[-1].unlink()  # as if killed after the checkpoint at 32
    assert train_variant(cfg, tmp_path, kind) == (run_dir, "resumed")
    assert checkpoint_timesteps(list_checkpoints(run_dir)[-1]) == 64
    assert train_variant(cfg, tmp_path, kind) == (run_dir, "kept")
    assert [p.name for p in tmp_path.iterdir()] == [run_dir.name]


def test_hoi_cli_errors(capsys, tmp_path):
    args = ["hoi", "--preset", "smoke", "--out", str(tmp_path)]
    assert main([*args, "--variants", "full,nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown variant 'nope'" in err and "variants: full, single_stage" in err
    assert main([*args, "--objects", "sphere", "no_such_object"]) == 2
    assert "unknown object 'no_such_object'" in capsys.readouterr().err
    assert main([*args, "--objects", "sphere", "sphere"]) == 2
    assert "objects repeat: sphere" in capsys.readouterr().err
    assert main([*args, "--latest"]) == 2
    assert "a HOI run keeps no best checkpoint" in capsys.readouterr().err
    assert main([*args, "--episodes", "0"]) == 2
    assert "need steps >= 1 and episodes >= 1" in capsys.readouterr().err
    assert main(["body", "--preset", "smoke", "--out", str(tmp_path), "--objects", "box"]) == 2
    assert "--objects is for hoi" in capsys.readouterr().err
    assert main(["hoi", "--preset", "hand_smoke", "--out", str(tmp_path)]) == 2
    assert "is for kind 'hand', not 'hoi'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
