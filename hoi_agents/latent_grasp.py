"""The latent grasp test: can a hand prior's latent close the hand on an object and lift it?

Per grasp reference (:func:`hoi_envs.grasp.cache.load_grasps`), in the detached-hand model
with the object free on a table (:func:`hoi_envs.grasp.hand_sim.synthesis_model` with its
table plane colliding, :func:`hoi_envs.grasp.verify.real_table`):

1. the hand in the reference grip's pre-shape approaches the reference's wrist pose from
   :data:`~hoi_envs.grasp.candidate.APPROACH_START_M` along the palm normal
   (:func:`hoi_envs.grasp.verify.approach_preshaped`, as in
   :func:`~hoi_envs.grasp.verify.close_lift`);
2. for :data:`CLOSE_DRIVE_S` the fingers are driven by one of three *drivers*:

   * ``latent``: the frozen prior at 30 Hz with one latent ``z_h`` held throughout,
     observing its own ``phi_h`` of the simulated hand; the finger PD targets follow from
     its actions exactly as in ``HandPrior-v0``, while the wrist's three hinges hold the
     reference's angles as in the other drivers (the prior drives the fingers: a wrist
     turn would swing the hand off the object, and placing the hand is the arm's job);
   * ``blend``: the scripted finger blend, PD targets ramped from the pre-shape to the
     reference's hinges (:func:`hoi_envs.grasp.verify.close_to`) and held;
   * ``zero``: the prior's action space at zero action (the fingers hold their angle);
   * ``clip_blend``: the blend towards the closed pose of the reference's grasp clip
     (:func:`hoi_envs.motion.grasp_clips.closing_pose`, backed off from the reference where
     its grasp interpenetrates more than 5 mm): what a prior that reproduced its demos
     exactly would lift, the ceiling of the ``latent`` share;

3. the table drops :data:`~hoi_envs.grasp.verify.LIFT_M` over
   :data:`~hoi_envs.grasp.verify.LIFT_S` (the hand's lift, see
   :func:`~hoi_envs.grasp.verify.lift`) and the hand holds for :data:`LIFT_HOLD_S`, the
   driver still acting. The reference counts as lifted when the object rose at least
   ``LIFT_M - MAX_SLIP_M`` and stayed within ``MAX_SLIP_M`` of its place in the hand.

The latent is found by a short search (:func:`search_latent`): the skill encoder's latent of
the reference's own closing clip (:mod:`hoi_envs.motion.grasp_clips`, encoder output
averaged over the closing transitions) and :data:`SEARCH_LATENTS` ``- 1`` random unit
latents each drive the closing with the object's collisions switched off; the one whose
fingers end closest to the reference's hinges is kept. The search never sees the object's
response or the lift. ``encoder`` results (the encoder's latent alone) are reported too.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Final

import mujoco
import numpy as np

from hoi_envs.envs.base import FINGER_RESIDUAL_SCALE, FRAME_SKIP
from hoi_envs.grasp.grips import Grip, grip_for
from hoi_envs.grasp.hand_sim import CLOSE_S, MAX_SLIP_M, SETTLE_S, GraspSim, contact_bodies
from hoi_envs.grasp.reference import GraspReference
from hoi_envs.grasp.verify import LIFT_M, approach_preshaped, close_to, lift, real_table
from hoi_envs.motion.grasp_clips import closing_pose
from hoi_envs.task.features import hand_features

__all__ = [
    "CLOSE_DRIVE_S",
    "DRIVERS",
    "LIFT_HOLD_S",
    "SEARCH_LATENTS",
    "HandDriver",
    "LatentGraspResult",
    "encoder_latent",
    "grasp_shares",
    "latent_grasp_test",
    "object_grasp_test",
    "search_latent",
    "split_grasp_test",
]

CLOSE_DRIVE_S: Final[float] = 1.5
"""Time the driver closes the hand before the lift (s): the grasp clips close in 0.5-1 s
after a short pre-shape hold; the blend's ramp and settle take 0.65 s of it."""
LIFT_HOLD_S: Final[float] = 2.0
"""Hold after the lift (s)."""
SEARCH_LATENTS: Final[int] = 16
"""Latents tried per reference by :func:`search_latent` (the encoder's and random ones)."""
SEARCH_SEED: Final[int] = 7
"""Seed of the search's random latents."""
DRIVERS: Final[tuple[str, ...]] = ("latent", "encoder", "blend", "zero", "clip_blend")
"""The finger drivers reported: searched latent, encoder latent, scripted blend, zero action
and the blend to the grasp clip's closed pose."""


class HandDriver:
    """The frozen hand prior acting on a synthesis model's hand, as in ``HandPrior-v0``.

    Observations are ``phi_h`` (:func:`hoi_envs.task.features.hand_features`) of the hand
    bodies relative to the mount; actions map to PD targets as the env's
    (:meth:`hoi_envs.envs.base.HumanoidEnv.pd_targets`): the wrist's three hinges to
    ``centre + half range x a``, the fingers' to ``angle + FINGER_RESIDUAL_SCALE x half
    range x a``, clipped to the control ranges.

    With ``wrist`` given, the wrist's PD targets are those angles whatever the action.

    Args:
        sim: The synthesis model.
        prior: A frozen hand prior (``prior(obs, z)`` -> actions), or None for zero action.
        wrist: ``(3,)`` wrist hinge targets to hold, or None (the action sets them).
    """

    def __init__(self, sim: GraspSim, prior: Any | None, wrist: np.ndarray | None = None) -> None:
        self.sim = sim
        self.prior = prior
        self.wrist = None if wrist is None else np.asarray(wrist, dtype=np.float64)
        m = sim.model
        self.lo, self.hi = m.actuator_ctrlrange[:, 0].copy(), m.actuator_ctrlrange[:, 1].copy()
        self.centre = (self.lo + self.hi) / 2
        self.half = (self.hi - self.lo) / 2
        self.is_finger = np.ones(m.nu, dtype=bool)
        self.is_finger[:3] = False  # the wrist's x, y, z hinges come first
        self.mount_body = int(m.body_mocapid.tolist().index(sim.mocap))

    def observation(self) -> np.ndarray:
        """``phi_h`` (192) of the current state (positions after the last kinematics)."""
        d, ids = self.sim.data, self.sim.hand_bodies
        return hand_features(
            d.xpos[ids],
            d.xmat[ids].reshape(-1, 3, 3),
            d.cvel[ids, :3],
            d.xmat[self.mount_body].reshape(3, 3),
        )

    def targets(self, action: np.ndarray) -> np.ndarray:
        """PD targets of an action in [-1, 1] at the current hinge angles."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        q = self.sim.data.qpos[self.sim.act_qpos]
        out = np.where(
            self.is_finger, q + FINGER_RESIDUAL_SCALE * self.half * a, self.centre + self.half * a
        )
        if self.wrist is not None:
            out[:3] = self.wrist
        return np.clip(out, self.lo, self.hi)

    def act(self, z: np.ndarray | None) -> None:
        """Set the PD targets for the next policy step (``z`` None or no prior: zero action)."""
        if self.prior is None or z is None:
            action = np.zeros(self.sim.model.nu)
        else:
            action = self.prior(self.observation(), z)
        self.sim.data.ctrl[:] = self.targets(action)

    def stepper(self, z: np.ndarray | None) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """A physics step that lets the driver act every :data:`FRAME_SKIP` steps."""
        count = [0]

        def step(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            if count[0] % FRAME_SKIP == 0:
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comVel(m, d)
                self.act(z)
            count[0] += 1
            mujoco.mj_step(m, d)

        return step


@dataclass(frozen=True)
class LatentGraspResult:
    """One reference under one driver.

    Attributes:
        object_name: The object (label).
        approach: The reference's approach string.
        driver: One of :data:`DRIVERS`.
        lifted: The object came up with the hand and stayed in it.
        rise: Height gain (m) of the object over the lift and hold.
        slip: Largest displacement (m) of the object in the wrist frame.
        contacts: Hand bodies touching the object when the lift starts.
        pose_error: Mean absolute finger hinge error (rad) to the reference at the lift.
    """

    object_name: str
    approach: str
    driver: str
    lifted: bool
    rise: float
    slip: float
    contacts: int
    pose_error: float

    def to_dict(self) -> dict:
        """JSON-ready fields."""
        return asdict(self)


def _pose_error(sim: GraspSim, ref: GraspReference) -> float:
    q = sim.data.qpos[sim.act_qpos]
    return float(np.mean(np.abs(q[3:] - ref.hand_qpos[3:])))


@contextlib.contextmanager
def _object_ghosted(sim: GraspSim) -> Iterator[None]:
    """The object collides with nothing (the fingers close on air); restored after."""
    m = sim.model
    g = sim.obj_geoms
    saved = (m.geom_contype[g].copy(), m.geom_conaffinity[g].copy())
    m.geom_contype[g] = 0
    m.geom_conaffinity[g] = 0
    try:
        yield
    finally:
        m.geom_contype[g], m.geom_conaffinity[g] = saved


def _close(sim: GraspSim, ref: GraspReference, grip: Grip, driver: HandDriver | None,
           z: np.ndarray | None, open_ctrl: np.ndarray,
           goal: np.ndarray | None = None) -> None:  # fmt: skip
    """The closing phase of :data:`CLOSE_DRIVE_S` under a driver.

    ``driver`` None is the blend to ``goal`` (default the reference's hinges).
    """
    m, d = sim.model, sim.data
    n = round(CLOSE_DRIVE_S / m.opt.timestep)
    if driver is None:
        close_to(sim, open_ctrl, ref.hand_qpos if goal is None else goal)
        done = round((CLOSE_S + SETTLE_S) / m.opt.timestep)
        for _ in range(max(0, n - done)):
            mujoco.mj_step(m, d)
        return
    step = driver.stepper(z)
    for _ in range(n):
        step(m, d)


def run_driver(sim: GraspSim, ref: GraspReference, name: str, driver: HandDriver | None,
               z: np.ndarray | None = None,
               goal: np.ndarray | None = None) -> LatentGraspResult:  # fmt: skip
    """One reference under one driver (module docstring).

    ``driver`` None is the blend, towards ``goal`` (default the reference's hinges); the
    pose error is always to the reference's hinges.
    """
    grip = grip_for(sim.grips, ref.approach)
    with real_table(sim):
        open_ctrl = approach_preshaped(sim, ref, grip)
        _close(sim, ref, grip, driver, z, open_ctrl, goal)
        err = _pose_error(sim, ref)
        contacts = int(contact_bodies(sim).sum())
        step = mujoco.mj_step if driver is None else driver.stepper(z)
        rise, slip = lift(sim, step=step, hold_s=LIFT_HOLD_S)
    lifted = slip <= MAX_SLIP_M and rise >= LIFT_M - MAX_SLIP_M
    return LatentGraspResult(sim.obj.name, ref.approach, name, bool(lifted), float(rise),
                             float(slip), contacts, err)  # fmt: skip


def encoder_latent(prior: Any, ref: GraspReference, sim: GraspSim) -> np.ndarray:
    """The encoder's latent of the reference's closing clip (unit vector).

    The clip is :func:`hoi_envs.motion.grasp_clips.grasp_clip_qpos` for this reference
    (seeded by the approach string); the encoder's outputs over the transitions from the
    start of the closing to the start of the opening are averaged and normalised.
    """
    import zlib

    from hoi_envs.motion.grasp_clips import closing_clip
    from hoi_envs.motion.playback import clip_disc_features

    grip = grip_for(sim.grips, ref.approach)
    clip, phases = closing_clip(ref, grip, seed=zlib.crc32(ref.approach.encode()))
    feats = clip_disc_features(clip, "hand")
    fps = clip.fps
    a = max(0, int(phases["close_start"] * fps))
    b = min(len(feats) - 1, int(np.ceil(phases["open_start"] * fps)))
    h = int(prior.history_len)
    rows = [feats[t - h : t + 1].reshape(-1) for t in range(max(a, h), b + 1)]
    q = prior.encode(np.asarray(rows)).mean(axis=0)
    return q / max(float(np.linalg.norm(q)), 1e-12)


def search_latent(
    prior: Any, ref: GraspReference, sim: GraspSim, n: int = SEARCH_LATENTS,
    seed: int = SEARCH_SEED,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The short search (module docstring): ``(best z, encoder z)``."""
    z_enc = encoder_latent(prior, ref, sim)
    rng = np.random.default_rng(seed)
    rand = rng.normal(size=(n - 1, z_enc.shape[0]))
    cands = np.vstack([z_enc[None], rand / np.linalg.norm(rand, axis=1, keepdims=True)])
    driver = HandDriver(sim, prior, wrist=ref.hand_qpos[:3])
    grip = grip_for(sim.grips, ref.approach)
    errors = []
    with real_table(sim), _object_ghosted(sim):
        for z in cands:
            open_ctrl = approach_preshaped(sim, ref, grip)
            _close(sim, ref, grip, driver, z, open_ctrl)
            errors.append(_pose_error(sim, ref))
    return cands[int(np.argmin(errors))], z_enc


def latent_grasp_test(prior: Any, sim: GraspSim, refs: Sequence[GraspReference],
                      label: str | None = None) -> list[LatentGraspResult]:  # fmt: skip
    """Every driver of :data:`DRIVERS` on every reference of one object's synthesis model."""
    out = []
    for ref in refs:
        latent = HandDriver(sim, prior, wrist=ref.hand_qpos[:3])
        zero = HandDriver(sim, None, wrist=ref.hand_qpos[:3])
        z, z_enc = search_latent(prior, ref, sim)
        runs = (("latent", latent, z), ("encoder", latent, z_enc), ("blend", None, None),
                ("zero", zero, None))  # fmt: skip
        for name, driver, zz in runs:
            res = run_driver(sim, ref, name, driver, zz)
            if label is not None:
                res = LatentGraspResult(**{**res.to_dict(), "object_name": label})
            out.append(res)
        hinges, _, _ = closing_pose(sim, ref, grip_for(sim.grips, ref.approach))
        res = run_driver(sim, ref, "clip_blend", None, goal=hinges)
        if label is not None:
            res = LatentGraspResult(**{**res.to_dict(), "object_name": label})
        out.append(res)
    return out


def grasp_shares(results: Sequence[LatentGraspResult]) -> dict[str, float | int | None]:
    """``<driver>_grasp_share`` per driver (None without results) and ``n_references``."""
    out: dict[str, float | int | None] = {}
    n = 0
    for name in DRIVERS:
        rows = [r for r in results if r.driver == name]
        n = max(n, len(rows))
        out[f"{name}_grasp_share"] = float(np.mean([r.lifted for r in rows])) if rows else None
    out["n_references"] = n
    return out


SEEN_OBJECTS: Final[tuple[str, ...]] = (
    "box",
    "cylinder",
    "sphere",
    "capsule",
    "mug_procedural",
    "mug",
    "duck",
    "random_000",
    "random_001",
    "random_002",
)
"""Training objects of the report's latent grasp test (the grasp clips' objects at the
library's scale); the held-out split is :data:`hoi_envs.grasp.object_sets.HELD_OUT_OBJECTS`."""


def object_grasp_test(prior: Any, specs: Sequence[str],
                      progress: Callable[[str], None] | None = None) -> dict[str, Any]:  # fmt: skip
    """The test on objects given by name, ``name@scale`` or mesh path; references on first use.

    Returns:
        The shares over all references (:func:`grasp_shares`), ``objects``: per object its
        shares or ``error`` (why it has no reference: the object or its synthesis failed),
        and ``references``: every result row.
    """
    from hoi_envs.grasp.cache import load_grasps
    from hoi_envs.grasp.hand_sim import synthesis_model
    from hoi_envs.grasp.object_sets import parse_object_spec
    from hoi_envs.grasp.synthesis import GraspSynthesisError
    from smplx_assets.humanoid.body import neutral_body
    from smplx_assets.objects.library import load_object
    from smplx_assets.objects.mesh import ObjectError

    rows: list[LatentGraspResult] = []
    per_object: dict[str, Any] = {}
    for text in specs:
        spec = parse_object_spec(str(text))
        try:
            obj = load_object(spec.name, scale=spec.scale)
            refs = load_grasps(obj)
        except (GraspSynthesisError, ObjectError) as e:
            per_object[spec.label] = {"error": str(e)}
            continue
        res = latent_grasp_test(prior, synthesis_model(obj, neutral_body()), refs, spec.label)
        rows += res
        per_object[spec.label] = grasp_shares(res)
        if progress is not None:
            progress(f"{spec.label}: {per_object[spec.label]}")
    return {**grasp_shares(rows), "objects": per_object,
            "references": [r.to_dict() for r in rows]}  # fmt: skip


def split_grasp_test(prior: Any, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The report's test: :data:`SEEN_OBJECTS` and the held-out split, each summarised."""
    from hoi_envs.grasp.object_sets import HELD_OUT_OBJECTS

    return {
        "seen": object_grasp_test(prior, SEEN_OBJECTS, progress),
        "held_out": object_grasp_test(prior, HELD_OUT_OBJECTS, progress),
        "drive": {
            "close_s": CLOSE_DRIVE_S,
            "lift_hold_s": LIFT_HOLD_S,
            "search_latents": SEARCH_LATENTS,
        },
    }
