import pytest
import yaml

from hoi_agents.training.config import dump_config, load_config, preset_names


def test_all_presets_load():
    assert set(preset_names()) == {
        f"{k}_{lvl}" for k in ("hand", "body", "hoi") for lvl in ("smoke", "cpu", "paper")
    }
    for name in preset_names():
        cfg = load_config(name)
        assert cfg.name == name and cfg.kind == name.split("_")[0]


def test_paper_constants_pinned():
    for kind in ("hand", "body"):
        cfg = load_config(f"{kind}_paper")
        assert cfg.env.n_envs == 8192 and cfg.ppo.n_steps == 32  # paper B.3
        assert cfg.ppo.learning_rate == 2e-5 and cfg.ppo.gamma == 0.99  # paper §3
        assert cfg.total_steps == 40_000 * 8192 * 32  # 40k epochs
        assert cfg.ppo.pi_net_arch == (1024, 1024, 512) and cfg.disc.hidden == (1024, 1024, 512)
        assert cfg.latent == type(cfg.latent)(dim=64, steps_min=1, steps_max=150)  # ASE
        d = cfg.disc
        assert (d.grad_penalty, d.logit_reg, d.weight_decay) == (5.0, 0.01, 1e-4)  # ASE
        assert cfg.diversity.weight == 0.01 and cfg.rewards.style_scale == 2.0
    assert load_config("body_paper").disc.cond_dim == 6  # t_b, t_h
    cpu = load_config("hand_cpu")
    assert cpu.ppo.log_std_init == -2.0 and cpu.ppo.pi_net_arch == (256, 256)
    assert 2 <= cpu.env.n_envs <= 4 and cpu.env.vec_env == "dummy"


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
    cfg = load_config("body_cpu").replace(env={"kwargs": {"a": 1}}, total_steps=7)
    dump_config(cfg, tmp_path / "c.yaml")
    assert load_config(tmp_path / "c.yaml") == cfg
