"""Ablation variants (data files) and the ablation runner: configs, resuming, tables, errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from hoi_agents.cli import ablate as ablate_cli
from hoi_agents.cli.ablate import PriorAblation, ablate, main
from hoi_agents.cli.report import training_log_figures
from hoi_agents.training.ablation_runner import train_variant
from hoi_agents.training.ablations import (
    ABLATION_DIR,
    ABLATION_KINDS,
    Variant,
    load_variants,
    merge_overrides,
    select_variants,
    variant_config,
)
from hoi_agents.training.checkpoint import checkpoint_timesteps, list_checkpoints
from hoi_agents.training.config import KINDS, config_to_dict
from hoi_agents.training.config_files import PRESET_DIR, dump_config, load_config, preset_names

REQUIRED = {
    "hand": {
        "all_fixes",
        "shipped",
        "no_sigma_fix",
        "no_diversity",
        "no_obs_norm",
        "no_latent_scale",
    },
    "body": {
        "all_fixes",
        "shipped",
        "no_sigma_fix",
        "no_pd_standing",
        "no_diversity",
        "no_obs_norm",
        "no_latent_scale",
    },
}


def _flat(d: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _changed(a, b) -> set[str]:
    fa, fb = _flat(config_to_dict(a)), _flat(config_to_dict(b))
    return {k for k in fa.keys() | fb.keys() if fa.get(k) != fb.get(k)} - {"name"}


@pytest.mark.parametrize("kind", KINDS)
def test_variant_files_apply_to_every_preset_and_change_only_their_keys(kind):
    variants = {v.name: v for v in load_variants(kind)}
    assert REQUIRED[kind] <= set(variants)
    assert all(v.description and "\n" not in v.description for v in variants.values())
    for level in ("smoke", "cpu"):
        base = load_config(f"{kind}_{level}")
        configs = {n: variant_config(base, v, 1234) for n, v in variants.items()}
        assert configs["all_fixes"] == base.replace(name=f"{base.name}_all_fixes", total_steps=1234)
        for name, cfg in configs.items():
            assert cfg.name == f"{base.name}_{name}" and cfg.total_steps == 1234
            if name not in ("all_fixes", "shipped"):  # all but one: exactly its own keys
                assert _changed(cfg, configs["all_fixes"]) <= set(_flat(variants[name].overrides))
                # (smoke leaves z unscaled already: no_latent_scale changes nothing there)
                assert level == "smoke" or _changed(cfg, configs["all_fixes"]), name
    cpu = {n: variant_config(load_config(f"{kind}_cpu"), v, 1) for n, v in variants.items()}
    assert (
        cpu["all_fixes"].ppo.log_std_init == -2.9 and cpu["no_sigma_fix"].ppo.log_std_init == -2.0
    )
    assert cpu["no_diversity"].diversity.weight == 0.0
    assert cpu["no_obs_norm"].policy.normalize_obs is False
    nls = cpu["no_latent_scale"].policy
    assert (nls.latent_scale, nls.action_head_gain) == (1.0, 0.01)
    # The first shipped cpu priors: every fix that maps onto a config field is off.
    shipped = cpu["shipped"]
    assert shipped.ppo.log_std_init == -2.0 and shipped.ppo.learning_rate == 3e-5
    assert (shipped.latent.dim, shipped.latent.steps_max) == (64, 150)
    assert shipped.disc.enc_learning_rate == shipped.disc.learning_rate == 1e-4
    assert shipped.disc.mask_demo_constant is False
    p = shipped.policy
    assert (p.normalize_obs, p.latent_scale, p.action_head_gain, p.bounds_coef) == (
        False,
        1.0,
        0.01,
        0.0,
    )
    assert p.kl_adaptive_target is None
    if kind == "body":
        for name in ("no_pd_standing", "shipped"):  # env kwargs merge: init_qpos stays
            assert cpu[name].env.kwargs == {"init_qpos": "library", "pd_reference": "limits_centre"}
        assert cpu["all_fixes"].env.kwargs["pd_reference"] == "standing"


def test_variant_files_are_not_presets():
    assert ABLATION_DIR.parent == PRESET_DIR
    assert sorted(p.stem for p in ABLATION_DIR.glob("*.yaml")) == sorted(ABLATION_KINDS)
    assert not set(ABLATION_KINDS) & set(preset_names())
    with pytest.raises(ValueError, match="neither a file nor a preset"):
        load_config("hand")


def test_merge_overrides_is_recursive_and_pure():
    base = {"env": {"kwargs": {"a": 1, "b": 2}, "n_envs": 4}, "ppo": {"x": [1, 2]}}
    merged = merge_overrides(base, {"env": {"kwargs": {"b": 3}}, "ppo": {"x": [5]}, "seed": 1})
    assert merged == {
        "env": {"kwargs": {"a": 1, "b": 3}, "n_envs": 4},
        "ppo": {"x": [5]},
        "seed": 1,
    }
    assert base["env"]["kwargs"] == {"a": 1, "b": 2}


def _write(path: Path, entries) -> Path:
    path.write_text(yaml.safe_dump({"variants": entries}), encoding="utf-8")
    return path


def _entry(name="v", overrides=None, description="one line"):
    return {"name": name, "description": description, "overrides": overrides or {}}


@pytest.mark.parametrize(
    ("entries", "match"),
    [
        (
            [_entry("bad", {"policy": {"normalise_obs": False}})],
            r"v\.yaml: variant 'bad': unknown key 'policy\.normalise_obs'",
        ),
        (
            [_entry("bad", {"ppo": {"n_steps": "many"}})],
            r"v\.yaml: variant 'bad': 'ppo\.n_steps' must be an integer",
        ),
        ([_entry("bad", {"total_steps": 5})], r"variant 'bad' overrides total_steps"),
        ([_entry("a"), _entry("a")], "duplicate variant names a"),
        ([_entry("Bad-Name")], "must be a lower-case identifier"),
        ([_entry("a", description="two\nlines")], "description must be one non-empty line"),
        ([{"name": "a", "overrides": {}}], "expected exactly name, description, overrides"),
        ([], "non-empty list"),
    ],
)
def test_bad_variant_files_name_file_and_variant(tmp_path, entries, match):
    path = _write(tmp_path / "v.yaml", entries)
    with pytest.raises(ValueError, match=match):
        load_variants("hand", path)


def test_unknown_kind_and_variant_names():
    with pytest.raises(ValueError, match="not 'foot'"):
        load_variants("foot")
    variants = load_variants("hand")
    with pytest.raises(ValueError, match=r"unknown variant 'nope'.*variants: all_fixes"):
        select_variants(variants, ["all_fixes", "nope"])
    assert [v.name for v in select_variants(variants, ["no_obs_norm", "all_fixes"])] == [
        "no_obs_norm",
        "all_fixes",
    ]
    assert select_variants(variants, None) == variants


def test_train_variant_resumes_a_killed_run_and_never_reuses_a_folder(tmp_path):
    base = load_config("hand_smoke")
    variant = Variant("no_obs_norm", "d", {"policy": {"normalize_obs": False}}, "<test>")
    cfg = variant_config(base, variant, 512)  # 4 updates: a checkpoint at 256 and at 512
    runs = tmp_path / "runs"
    # Killed before its first checkpoint: left as it is, a new run starts beside it.
    empty = runs / f"{cfg.name}-000"
    empty.mkdir(parents=True)
    dump_config(cfg, empty / "config.yaml")
    # Another budget under the same name is another run.
    other = runs / f"{cfg.name}-007"
    other.mkdir()
    dump_config(cfg.replace(total_steps=1024), other / "config.yaml")
    kind = PriorAblation("hand")
    run_dir, action = train_variant(cfg, runs, kind)
    assert (run_dir.name, action) == (f"{cfg.name}-001", "trained")
    assert not list_checkpoints(empty) and not list_checkpoints(other)
    ckpts = list_checkpoints(run_dir)
    assert [checkpoint_timesteps(c) for c in ckpts] == [256, 512]
    ckpts[-1].unlink()  # as if killed after the checkpoint at 256
    assert train_variant(cfg, runs, kind) == (run_dir, "resumed")
    assert checkpoint_timesteps(list_checkpoints(run_dir)[-1]) == 512
    assert train_variant(cfg, runs, kind) == (run_dir, "kept")
    names = sorted(p.name for p in runs.iterdir())
    assert names == [f"{cfg.name}-{i}" for i in ("000", "001", "007")]


def test_ablation_writes_tables_and_skips_finished_variants(tmp_path, monkeypatch):
    out = tmp_path / "abl"
    lines: list[str] = []
    # NOTE: SB3 logs an update's train/ figures with the next rollout: 2 updates for a KL.
    kw = dict(steps=256, variants=["all_fixes", "no_pd_standing"], episodes=2, preset="smoke")
    result = ablate("body", out, log=lines.append, **kw)
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert runs == ["body_smoke_all_fixes-000", "body_smoke_no_pd_standing-000"]
    data = json.loads((out / "ablation_body.json").read_text())
    assert data == json.loads(json.dumps(result))
    assert list(data["variants"]) == ["all_fixes", "no_pd_standing"]
    for entry in data["variants"].values():
        row = entry["row"]
        assert row["steps"] == 256 and row["samples_per_s"] > 0 and row["approx_kl"] >= 0
        assert 0 <= row["upright_share"] <= 1 and row["z_sensitivity_sigma"] >= 0
        assert entry["report"]["episodes"] == 2
    # Two PD references: two env settings, each with its own zero/random-action pair.
    assert [b["name"] for b in data["baselines"]] == [
        "zero_action [all_fixes]",
        "random_action [all_fixes]",
        "zero_action [no_pd_standing]",
        "random_action [no_pd_standing]",
    ]
    zero = data["baselines"][0]
    assert (
        zero["upright_share"]
        == data["variants"]["all_fixes"]["report"]["zero_action"]["upright_share"]
        and zero["z_sensitivity_sigma"] is None
    )
    md = (out / "ablation_body.md").read_text()
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert len(table) == 1 + 2 + 4 and "| upright share |" in table[0]
    assert table[1].startswith("| all_fixes | ") and "| random_action [no_pd_standing] |" in md
    assert "PD targets around the joint limits' centre" in md
    assert all(line.startswith("body ") and "trained" in line for line in lines)

    # Second call: nothing is retrained or re-scored, no new run folder, same tables.
    def fail(*args, **kwargs):
        raise AssertionError("a finished variant was retrained or re-scored")

    monkeypatch.setattr(ablate_cli, "run_training", fail)
    monkeypatch.setattr(ablate_cli, "resume_training", fail)
    monkeypatch.setattr(ablate_cli, "report", fail)
    lines.clear()
    again = ablate("body", out, log=lines.append, **kw)
    assert sorted(p.name for p in (out / "runs").iterdir()) == runs
    assert again["variants"] == result["variants"] and all("kept" in line for line in lines)
    assert (out / "ablation_body.md").read_text() == md
    # A subset keeps the variants scored before; another budget does not overwrite them.
    ablate("body", out, log=lines.append, **{**kw, "variants": ["no_pd_standing"]})
    assert list(json.loads((out / "ablation_body.json").read_text())["variants"]) == [
        "all_fixes",
        "no_pd_standing",
    ]
    # An entry whose run no longer matches its variant's settings leaves the table.
    data = json.loads((out / "ablation_body.json").read_text())
    data["variants"]["all_fixes"]["run_dir"] = "runs/body_smoke_no_pd_standing-000"
    (out / "ablation_body.json").write_text(json.dumps(data))
    ablate("body", out, log=lines.append, **{**kw, "variants": ["no_pd_standing"]})
    assert list(json.loads((out / "ablation_body.json").read_text())["variants"]) == [
        "no_pd_standing"
    ]
    with pytest.raises(ValueError, match=r"another setup.*choose another --out"):
        ablate("body", out, **{**kw, "steps": 384})


def test_cli_errors(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["foot"])
    assert exc.value.code == 2 and "invalid choice: 'foot'" in capsys.readouterr().err
    args = ["hand", "--preset", "smoke", "--out", str(tmp_path)]
    assert main([*args, "--variants", "all_fixes,nope"]) == 2
    assert "unknown variant 'nope'" in capsys.readouterr().err
    assert main([*args, "--steps", "0"]) == 2
    assert "need steps >= 1" in capsys.readouterr().err
    assert main(["hand", "--preset", "body_smoke", "--out", str(tmp_path)]) == 2
    assert "is for kind 'body', not 'hand'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_training_log_figures_summarise_a_single_update(tmp_path):
    seg = tmp_path / "logs" / "seg-000"
    seg.mkdir(parents=True)
    (seg / "progress.csv").write_text(
        "time/fps,time/total_timesteps,train/approx_kl_update\n900,128,\n800,256,0.25\n"
    )
    figs = training_log_figures(tmp_path)
    assert figs["samples_per_s"] == 800 and figs["steps"] == 256
    assert figs["train/approx_kl_update_last10pct"] == figs["train/approx_kl_update_first10pct"]
    assert figs["train/approx_kl_update_last10pct"] == 0.25
