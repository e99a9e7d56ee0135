"""The contact model: named settings, validation, and what reaches the compiled scene."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from smplx_assets.contact import (
    CONTACT_MODELS,
    DEFAULT_CONTACT_MODEL,
    LEGACY,
    ContactModel,
    ContactModelError,
    contact_model,
)
from smplx_assets.objects.library import load_object
from smplx_assets.scene import SceneConfig, build_scene


def _hand_and_object_geoms(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "right_index3")
    obj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    return np.flatnonzero(model.geom_bodyid == hand), np.flatnonzero(
        (model.geom_bodyid == obj) & (model.geom_contype > 0)
    )


def test_names_resolve_and_the_default_is_named():
    assert DEFAULT_CONTACT_MODEL in CONTACT_MODELS
    assert contact_model(None) is CONTACT_MODELS[DEFAULT_CONTACT_MODEL]
    assert contact_model("legacy") is LEGACY
    custom = LEGACY.replace(name="custom", impratio=5.0)
    assert contact_model(custom) is custom
    with pytest.raises(ContactModelError, match=r"unknown contact model 'soft'.*legacy"):
        contact_model("soft")


def test_legacy_is_the_setting_old_checkpoints_were_trained_on():
    m = build_scene(SceneConfig(object=load_object("box"), contact="legacy"))
    assert m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert m.opt.impratio == 1.0 and m.opt.noslip_iterations == 0
    hand, obj = _hand_and_object_geoms(m)
    assert set(m.geom_condim[hand]) == {3} and set(m.geom_condim[obj]) == {4}
    np.testing.assert_allclose(m.geom_friction[hand], [[1.2, 0.02, 0.001]] * len(hand))
    np.testing.assert_allclose(m.geom_friction[obj], [[1.0, 0.01, 0.001]] * len(obj))
    np.testing.assert_allclose(m.geom_solref[hand], [[0.02, 1.0]] * len(hand))  # MuJoCo's


def test_every_field_reaches_the_compiled_model():
    model = ContactModel(
        name="test", cone="elliptic", impratio=10.0, noslip_iterations=5, hand_condim=4,
        object_condim=6, hand_friction=(1.5, 0.03, 0.002), object_friction=(0.9, 0.02, 0.001),
        hand_solref=(0.01, 1.0), hand_solimp=(0.95, 0.99, 0.001, 0.5, 2.0), hand_margin=0.001,
    )  # fmt: skip
    m = build_scene(SceneConfig(object=load_object("box"), contact=model))
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.opt.impratio == 10.0 and m.opt.noslip_iterations == 5
    hand, obj = _hand_and_object_geoms(m)
    assert set(m.geom_condim[hand]) == {4} and set(m.geom_condim[obj]) == {6}
    np.testing.assert_allclose(m.geom_friction[hand][0], [1.5, 0.03, 0.002])
    np.testing.assert_allclose(m.geom_friction[obj][0], [0.9, 0.02, 0.001])
    np.testing.assert_allclose(m.geom_solref[hand][0], [0.01, 1.0])
    np.testing.assert_allclose(m.geom_solimp[hand][0], [0.95, 0.99, 0.001, 0.5, 2.0])
    np.testing.assert_allclose(m.geom_margin[hand], 0.001)
    # the body's other geoms keep the humanoid class
    pelvis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pelvis")
    assert set(m.geom_condim[m.geom_bodyid == pelvis]) == {3}


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("cone", "round"),
        ("impratio", 0.0),
        ("impratio", float("nan")),
        ("noslip_iterations", -1),
        ("hand_condim", 2),
        ("object_condim", 5),
        ("hand_friction", (1.0, 0.1)),
        ("object_friction", (-1.0, 0.0, 0.0)),
        ("hand_solref", (0.0, 1.0)),
        ("hand_solimp", (0.9, 1.2, 0.001, 0.5, 2.0)),
        ("hand_margin", -0.001),
    ],
)
def test_values_mujoco_rejects_are_errors_naming_them(field, value):
    with pytest.raises(ContactModelError, match=f"'bad': {field} = "):
        ContactModel(name="bad", **{field: value})
