"""Pure figures of the prior report: target windows, fingertip spread, demo-pose distance."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_agents.cli.report import _demo_distance_cm, _spread_cm, _windows, reduction


def _info(root, cond):
    return {"root_target": np.asarray(root, float), "enc_cond": np.asarray(cond, float)}


def test_windows_relative_reduction():
    # Window 1: root 2 -> 1, wrist 1 -> 0.25; window 2: root 1 -> 1.5, wrist 2 -> 2.
    infos = [
        _info([5, 0], [2, 0, 0, 1, 0, 0]),
        _info([5, 0], [1.5, 0, 0, 0.5, 0, 0]),
        _info([5, 0], [1, 0, 0, 0, 0.25, 0]),
        _info([7, 0], [0, 1, 0, 0, 0, 2]),
        _info([7, 0], [0, 1.5, 0, 0, 0, 2]),
    ]
    root, wrist = _windows(infos)
    np.testing.assert_allclose(root, [[2, 1], [1, 1.5]])
    np.testing.assert_allclose(wrist, [[1, 0.25], [2, 2]])
    assert reduction(root) == pytest.approx(1 - 2.5 / 3) and reduction(wrist) == pytest.approx(0.25)
    one_step = _windows(infos[:1])  # a one-step window has no reduction
    assert one_step[0].shape == (0, 2) and reduction(one_step[0]) is None


def test_spread_and_demo_distance():
    tips = np.zeros((2, 5, 3))
    tips[1, :, 0] = 0.02  # every fingertip 2 cm apart: 1 cm from the mean each
    assert _spread_cm(tips) == pytest.approx(1.0)
    assert _spread_cm(np.repeat(tips[:1], 4, 0)) == 0.0
    demo = np.stack([tips[0], tips[0] + 0.1])
    assert _demo_distance_cm(tips, demo) == pytest.approx((0.0 + 2.0) / 2)


def test_body_report_env_overrides_reach_the_env(monkeypatch):
    from hoi_agents.cli.report import body_report
    from hoi_agents.training.prior import load_prior

    prior = load_prior("body")
    made = []
    make_env = prior.make_env

    def spy(**kwargs):
        env = make_env(**kwargs)
        made.append(env.unwrapped)
        return env

    monkeypatch.setattr(prior, "make_env", spy)
    drive = {"share": 1.0}
    res = body_report(prior, episodes=1, steps=3, env_overrides={"external_drive": drive})
    assert made[0].external_driven and made[0].external_drive.share == 1.0
    assert res["env_kwargs"] == {**prior.env_kwargs, "external_drive": drive}


def test_report_cli_env_kwargs_errors(tmp_path, capsys):
    from hoi_agents.cli.report import main

    for argv, message in [
        (["body", "--env-kwargs", '{"a": 1}'], "--env-kwargs needs --out"),
        (["body", "--env-kwargs", "{a", "--out", "x.json"], "not JSON"),
        (["body", "--env-kwargs", "[1]", "--out", "x.json"], "must be a JSON object"),
    ]:
        with pytest.raises(SystemExit):
            main(argv)
        assert message in capsys.readouterr().err
    out = tmp_path / "r.json"
    assert main(["hand", "--env-kwargs", '{"a": 1}', "--out", str(out)]) == 2
    assert "are for body priors" in capsys.readouterr().err and not out.exists()


WALKING_KEYS = ("root_reach_share", "root_reach_windows", "time_to_reach_s",
                "heading_error_deg_at_arrival", "foot_skating", "foot_skating_walking_clips",
                "foot_skating_vs_clips", "skates_within_2x_clips", "steps_per_metre",
                "lift_offs_per_half_metre", "upright_share")  # fmt: skip


def test_body_report_walking_figures_for_all_rows():
    from hoi_agents.cli.report import body_report
    from hoi_agents.training.prior import load_prior

    res = body_report(load_prior("body"), episodes=1, steps=12, seed=3)
    assert res["seed"] == 3
    clips = res["walking_clips"]
    assert clips["clips"] and clips["foot_skating"] >= 0 and clips["steps_per_metre"] > 0
    for row in ("prior", "zero_action", "random_action"):
        assert set(WALKING_KEYS) <= set(res[row]), row
        assert 0.0 <= res[row]["foot_skating"] <= 1.0
        assert res[row]["foot_skating_walking_clips"] == clips["foot_skating"]


def test_report_cli_seed(capsys):
    from hoi_agents.cli.report import build_parser, main

    assert build_parser().parse_args(["body"]).seed == 0
    assert build_parser().parse_args(["body", "--seed", "7"]).seed == 7
    with pytest.raises(SystemExit):
        main(["hand", "--grasp-objects", "mug", "--seed", "7"])
    assert "--grasp-objects takes none" in capsys.readouterr().err


def test_hand_report_seed_changes_the_rollouts_not_the_keys():
    from hoi_agents.cli.report import hand_report
    from hoi_agents.training.prior import load_prior

    prior = load_prior("hand")
    a = hand_report(prior, n_latents=2, steps=6, seed=0)
    b = hand_report(prior, n_latents=2, steps=6, seed=5)
    assert set(a) == set(b)
    assert a["prior"]["alignment"] != b["prior"]["alignment"]
