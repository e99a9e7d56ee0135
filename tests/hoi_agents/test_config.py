import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import yaml

from hoi_agents.training.config import (
    AdversarialConfig,
    DiscConfig,
    LatentConfig,
    PolicyConfig,
    RunConfig,
    config_to_dict,
    upgrade_adversarial,
)
from hoi_agents.training.config_files import PRESET_DIR, dump_config, load_config, preset_names
from hoi_agents.training.hoi_config import HOI_KIND, HOIRunConfig
from hoi_envs.envs.external_drive import ExternalDrive
from hoi_envs.task.rewards import BodyPriorRewardConfig


def test_all_presets_load():
    assert set(preset_names()) == {
        f"{k}_{lvl}" for k in ("hand", "body", "hoi") for lvl in ("smoke", "cpu", "paper")
    } | {"hoi_cpu_clone", "body_cpu_external", "body_cpu_reach", "hand_cpu_div", "body_cpu_track",
           "body_cpu_reach_bc", "body_cpu_reach_bc_dense", "track_cpu", "track_smoke",
           "track_cpu_fine", "body_walk_cpu"}  # fmt: skip
    for name in preset_names():
        cfg = load_config(name)
        kind = name.split("_")[0]
        assert cfg.name == name and cfg.kind == ("body" if kind == "track" else kind)


def test_paper_constants_are_the_defaults():
    cfg = RunConfig()
    assert cfg.env.n_envs == 8192 and cfg.ppo.n_steps == 32  # paper B.3
    assert cfg.ppo.learning_rate == 2e-5 and cfg.ppo.gamma == 0.99  # paper §3
    assert cfg.disc.learning_rate == 2e-5 == cfg.disc.enc_learning_rate  # paper §3: all nets
    assert cfg.total_steps == 40_000 * 8192 * 32  # paper B.3: 40k epochs
    assert cfg.ppo.fixed_log_std  # paper §3: constant variance
    # ASE where the paper is silent
    assert cfg.ppo.pi_net_arch == (1024, 1024, 512) and cfg.disc.hidden == (1024, 1024, 512)
    assert (cfg.ppo.batch_size, cfg.ppo.n_epochs, cfg.ppo.gae_lambda) == (16384, 6, 0.95)
    assert cfg.ppo.clip_range == 0.2 and cfg.ppo.log_std_init == -2.9
    assert cfg.latent == LatentConfig(dim=64, steps_min=1, steps_max=150)
    d = cfg.disc
    assert (d.grad_penalty, d.logit_reg, d.weight_decay) == (5.0, 0.01, 1e-4)
    assert (d.batch_size, d.replay_capacity, d.replay_keep_prob) == (4096, 200_000, 0.01)
    assert (cfg.diversity.weight, cfg.diversity.target) == (0.01, 1.0)
    r = cfg.rewards
    assert (r.task, r.style, r.enc, r.style_scale, r.enc_scale) == (0.0, 0.5, 0.5, 2.0, 1.0)
    p = cfg.policy
    assert p.normalize_obs and p.bounds_coef == 10.0 and p.latent_scale == 1.0
    assert p.kl_adaptive_target is None and p.latent_embed == ()
    assert cfg.checkpoint_every == 50


def test_presets_list_only_overrides():
    for name in preset_names():
        raw = yaml.safe_load((PRESET_DIR / f"{name}.yaml").read_text())
        is_hoi = raw.get("kind") == HOI_KIND
        defaults = config_to_dict(HOIRunConfig() if is_hoi else RunConfig())
        for group, value in raw.items():
            if isinstance(value, dict):
                for key, v in value.items():
                    if (group, key) == ("env", "id"):  # a preset always names its env
                        continue
                    if key not in defaults[group]:  # a free-form overrides dict (task_reward)
                        assert isinstance(defaults[group], dict) and not defaults[group], name
                        continue
                    assert v != defaults[group][key], f"{name}: {group}.{key} repeats the default"
            elif group not in ("name", "kind"):  # a preset always names itself
                assert value != defaults[group], f"{name}: {group} repeats the default"
    paper = {"hand": load_config("hand_paper"), "body": load_config("body_paper")}
    # The paper hand preset is the defaults with the grasp clips as its demo motions.
    grasp = {"demo_source_factory": "hoi_envs.motion.demo:hand_grasp_demo_source",
             "env": {"kwargs": {"reference_poses": "synergy+grasp"}, "vec_env": "batched",
                     "backend": "mujoco_warp:cuda"}}  # fmt: skip
    assert paper["hand"].replace(name="x") == RunConfig(name="x").replace(**grasp)
    assert paper["body"].disc.cond_dim == 6  # t_b, t_h
    assert paper["body"].env.kwargs["pd_reference"] == "limits_centre"
    assert paper["body"].env.backend == "mujoco_warp:cuda" == paper["hand"].env.backend
    with pytest.raises(ValueError, match=r"needs env\.vec_env: batched"):
        load_config("body_cpu").replace(env={"backend": "mujoco_warp:cpu"})
    with pytest.raises(ValueError, match="mujoco_batch"):
        load_config("body_cpu").replace(env={"vec_env": "batched", "backend": "warp"})


def test_cpu_presets():
    for kind in ("hand", "body"):
        cpu = load_config(f"{kind}_cpu")
        assert cpu.ppo.log_std_init == -2.9 and cpu.ppo.pi_net_arch == (256, 256)
        assert cpu.latent == LatentConfig(dim=16, steps_min=1, steps_max=30)
        assert cpu.disc.enc_learning_rate > cpu.disc.learning_rate
        assert cpu.best_metric
    assert load_config("body_cpu").env.kwargs["pd_reference"] == "standing"


def test_body_cpu_external_is_body_cpu_with_the_external_drive_on_one_worker():
    base, ext = load_config("body_cpu"), load_config("body_cpu_external")
    kwargs = dict(ext.env.kwargs)
    drive = kwargs.pop("external_drive")
    assert kwargs == base.env.kwargs and 0 < drive["share"] < 1
    assert ext.env.n_workers == 1 and ext.env.n_envs == base.env.n_envs
    same = ext.replace(name=base.name, env={"kwargs": base.env.kwargs, "n_workers": 2})
    assert same == base


def test_body_cpu_track_is_body_cpu_external_with_the_closed_loop_reach():
    ext, track = load_config("body_cpu_external"), load_config("body_cpu_track")
    old, new = ext.env.kwargs["external_drive"], track.env.kwargs["external_drive"]
    assert new["mode"] == "wrist_target" and new["share"] == old["share"]
    assert new["load_kg"] == old["load_kg"]
    same = track.replace(name=ext.name, env={"kwargs": ext.env.kwargs})
    assert same == ext
    env = gym.make(track.env.id, **track.env.kwargs).unwrapped
    assert env.external_drive == ExternalDrive(**new)
    env.close()


def test_body_cpu_reach_bc_is_body_cpu_with_the_reach_as_a_teacher():
    base, bc = load_config("body_cpu"), load_config("body_cpu_reach_bc")
    drive = bc.env.kwargs["external_drive"]
    # The reach drives nothing (share 0): it only labels the states the policy reaches.
    assert drive["share"] == 0.0 and drive["mode"] == "wrist_target" and drive["report_actions"]
    assert bc.policy.drive_bc_coef == 5.0 > PolicyConfig().drive_bc_coef == 0.0
    assert bc.policy.drive_bc_key == "drive_action"
    same = bc.replace(name=base.name, env={"kwargs": base.env.kwargs},
                      policy={"drive_bc_coef": 0.0})  # fmt: skip
    assert same == base
    env = gym.make(bc.env.id, **bc.env.kwargs).unwrapped
    _, info = env.reset(seed=0)
    assert np.isfinite(info["drive_action"][env.external_actuators]).all()
    env.close()
    with pytest.raises(ValueError, match="drive_bc_coef must be >= 0, got -1"):
        PolicyConfig(drive_bc_coef=-1.0)


def test_body_cpu_reach_bc_dense_adds_a_denser_wrist_reward_to_the_teacher_preset():
    bc, dense = load_config("body_cpu_reach_bc"), load_config("body_cpu_reach_bc_dense")
    assert dense.env.kwargs["reward_config"] == {"beta_h": 0.05}
    assert BodyPriorRewardConfig().beta_h == 0.005  # the paper's, the env's default
    assert dense.rewards.task == 1.0 > bc.rewards.task == 0.5
    kwargs = {k: v for k, v in dense.env.kwargs.items() if k != "reward_config"}
    same = dense.replace(name=bc.name, env={"kwargs": kwargs, "n_workers": bc.env.n_workers},
                         rewards={"task": bc.rewards.task})  # fmt: skip
    assert same == bc


def test_hand_cpu_div_is_synergy_only_hand_cpu_with_a_stronger_diversity_term_on_one_worker():
    base, div = load_config("hand_cpu"), load_config("hand_cpu_div")
    assert div.diversity.weight == 0.1 > base.diversity.weight == 0.01
    assert div.env.n_workers == 1 and div.env.n_envs == base.env.n_envs
    # hand_cpu learns from the grasp clips too; hand_cpu_div fine-tunes the synergy-only prior.
    assert base.env.kwargs == {"reference_poses": "synergy+grasp"} and not div.env.kwargs
    assert base.demo_source_factory.endswith(":hand_grasp_demo_source")
    same = div.replace(
        name=base.name,
        env={"n_workers": 2, "kwargs": base.env.kwargs},
        diversity={"weight": 0.01},
        demo_source_factory=base.demo_source_factory,
    )
    assert same == base


def test_body_cpu_reach_is_body_cpu_external_with_a_wider_drive():
    ext, reach = load_config("body_cpu_external"), load_config("body_cpu_reach")
    old, new = ext.env.kwargs["external_drive"], reach.env.kwargs["external_drive"]
    assert new["share"] == old["share"] and new["load_kg"] == old["load_kg"]
    assert new["amplitude"] > old["amplitude"] and 0 < new["reach_share"] < 1
    twist = new["spine_axis_amplitude"][2]
    assert twist > old["spine_amplitude"] >= max(new["spine_axis_amplitude"][:2])
    same = reach.replace(name=ext.name, env={"kwargs": ext.env.kwargs})
    assert same == ext
    # the env takes it (the reach pose names driven hinges, inside their ranges)
    env = gym.make(reach.env.id, **reach.env.kwargs).unwrapped
    assert env.external_drive == ExternalDrive(**new) and env.external_drive.reach_pose
    # its poses cover the scripted reach's: right collar at its limits, spine1 twisted 0.3 rad
    rng = np.random.default_rng(0)
    poses = np.array([env._script.sample_pose(rng) for _ in range(3000)])
    names = [env.actuator_names[i] for i in env.external_actuators]
    col = {n: poses[:, k] for k, n in enumerate(names)}
    assert col["right_collar_x"].min() < -0.28 and col["right_collar_z"].max() > 0.38
    assert np.abs(col["spine1_z"]).max() > 0.29
    assert col["spine1_x"].max() < 0.5  # forward bends stay moderate
    env.close()


def test_run_config_does_not_repeat_the_adversarial_fields():
    own = {f.name for f in dataclasses.fields(RunConfig)} - {
        f.name for f in dataclasses.fields(AdversarialConfig)
    }
    assert issubclass(RunConfig, AdversarialConfig)
    assert own.isdisjoint({"latent", "disc", "rewards", "diversity", "policy"})
    cfg = load_config("body_cpu")
    assert cfg.adversarial == AdversarialConfig(
        cfg.latent, cfg.disc, cfg.rewards, cfg.diversity, cfg.policy
    )


def test_upgrade_fills_missing_fields_from_old_pickles():
    old = AdversarialConfig()
    object.__setattr__(old, "disc", DiscConfig())
    del old.disc.__dict__["mask_demo_constant"]
    del old.__dict__["policy"]
    old.diversity.__dict__["batch_size"] = 512  # a field that no longer exists
    new = upgrade_adversarial(old)
    assert new.disc.mask_demo_constant is False and new.policy == PolicyConfig()
    assert upgrade_adversarial(None) == AdversarialConfig()


def test_unknown_key_names_key_and_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump({"kind": "hand", "ppo": {"n_stepz": 3}}))
    with pytest.raises(ValueError, match=r"bad\.yaml.*ppo\.n_stepz"):
        load_config(p)
    p.write_text(yaml.safe_dump({"kindd": "hand"}))
    with pytest.raises(ValueError, match="unknown key 'kindd'"):
        load_config(p)


def test_bad_values_rejected(tmp_path):
    p = tmp_path / "bad.yaml"
    for data, match in [
        ({"kind": "foot"}, "kind must be one of"),
        ({"ppo": {"n_steps": "many"}}, "ppo.n_steps' must be an integer"),
        ({"latent": {"steps_min": 10, "steps_max": 2}}, "steps_min <= steps_max"),
        ({"env": {"vec_env": "ray"}}, "vec_env"),
    ]:
        p.write_text(yaml.safe_dump(data))
        with pytest.raises(ValueError, match=match):
            load_config(p)
    with pytest.raises(ValueError, match="neither a file nor a preset"):
        load_config("hand_huge")


def test_dump_round_trip(tmp_path):
    cfg = load_config("body_cpu").replace(env={"kwargs": {"reset_noise": 0.05}}, total_steps=7)
    dump_config(cfg, tmp_path / "c.yaml")
    assert load_config(tmp_path / "c.yaml") == cfg
