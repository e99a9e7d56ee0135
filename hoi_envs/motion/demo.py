"""Demo transitions ``(phi^D(s), phi^D(s'))`` of the default clips for the discriminator.

:func:`demo_source` is the factory the agents layer calls (``hoi_agents.training.config``'s
``demo_source_factory = "hoi_envs.motion:demo_source"``, as ``factory(kind, history_len)``).
The features of every clip come from :func:`hoi_envs.motion.playback.clip_disc_features`,
i.e. from the environment's own feature code. A transition is ``history_len + 1``
consecutive frames of one clip (30 Hz = one policy step apart), oldest first, flattened;
it never spans two clips. Sampling is uniform over all transitions of all clips, i.e.
clips are weighted by their length.

The per-process buffer is built once per ``kind`` and cached in memory; the features are
also cached on disk (``HOI_CACHE_DIR/motion/<library key>/features_<kind>_<code hash>.npz``)
keyed by the library version and a hash of the feature, environment and model code, so a
change to any of them rebuilds the buffer.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Final

import numpy as np

from hoi_envs.motion.library import group_key, library_dir, list_clips, load_clip
from hoi_envs.motion.playback import PLAYBACK_ENVS, clip_disc_features
from hoi_envs.util.io import write_npz

FEATURE_CODE_FILES: Final[tuple[str, ...]] = (
    "hoi_envs/task/features.py",
    "hoi_envs/util/rotations.py",
    "hoi_envs/envs/base.py",
    "hoi_envs/envs/hand_prior.py",
    "hoi_envs/envs/body_prior.py",
    "hoi_envs/motion/playback.py",
    "hoi_envs/motion/clip.py",
    "smplx_assets/humanoid/mjcf.py",
    "smplx_assets/humanoid/body.py",
    "smplx_assets/humanoid/actuation.py",
    "smplx_assets/scene.py",
    "smplx_assets/humanoid/pose.py",
)
"""Sources that determine the demo features (repository-relative); part of the cache key."""

_REPO: Final = Path(__file__).resolve().parents[2]
_FEATURES: dict[str, tuple[list[str], list[np.ndarray], float]] = {}


class MotionDemoSource:
    """Demo transitions over a set of per-clip feature sequences.

    Args:
        features: Per clip, ``(T_i, D)`` features of consecutive frames.
        history_len: Frames before ``s'`` in a transition (``>= 1``).
        names: Clip names (for reports).
        build_seconds: Time it took to build the features (for reports).

    Raises:
        ValueError: If ``history_len < 1``, the feature widths differ, or no clip is long
            enough for one transition.
    """

    def __init__(
        self,
        features: list[np.ndarray],
        history_len: int = 1,
        names: list[str] | None = None,
        build_seconds: float = 0.0,
    ) -> None:
        if int(history_len) != history_len or history_len < 1:
            raise ValueError(f"history_len must be an integer >= 1, got {history_len!r}")
        self.history_len = int(history_len)
        widths = {f.shape[1] for f in features}
        if len(widths) != 1:
            raise ValueError(f"all clips need the same feature width, got {sorted(widths)}")
        self.feat_dim = widths.pop()
        self.names = list(names) if names is not None else [str(i) for i in range(len(features))]
        self.frames = np.concatenate(features).astype(np.float32)
        offsets = np.cumsum([0] + [f.shape[0] for f in features])
        starts = [
            np.arange(o, o + f.shape[0] - self.history_len) for o, f in zip(offsets[:-1], features)
        ]
        self.starts = np.concatenate(starts) if starts else np.zeros(0, int)
        if self.starts.size == 0:
            raise ValueError(
                f"no clip has more than history_len = {self.history_len} frames; no transitions"
            )
        self.build_seconds = float(build_seconds)
        self._offsets = np.arange(self.history_len + 1)

    @property
    def dim(self) -> int:
        """Width of one transition, ``(history_len + 1) * feat_dim``."""
        return (self.history_len + 1) * self.feat_dim

    @property
    def n_transitions(self) -> int:
        """Number of distinct transitions."""
        return int(self.starts.size)

    def transitions(self, index: np.ndarray) -> np.ndarray:
        """Transitions by index in ``[0, n_transitions)``: ``(n, dim)``, oldest frame first."""
        rows = self.starts[np.asarray(index)][:, None] + self._offsets
        return self.frames[rows].reshape(rows.shape[0], self.dim)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` transitions drawn uniformly with replacement: ``(n, dim)`` float32."""
        return self.transitions(rng.integers(self.n_transitions, size=int(n)))


def feature_code_hash() -> str:
    """Hash of :data:`FEATURE_CODE_FILES` (part of the feature cache key)."""
    h = hashlib.sha256()
    for rel in FEATURE_CODE_FILES:
        path = _REPO / rel
        h.update(rel.encode())
        h.update(path.read_bytes() if path.exists() else b"")
    return h.hexdigest()[:12]


def _cache_path(kind: str, groups: tuple[str, ...] | None = None) -> Path:
    # NOTE: the groups' keys, not only their names: a group built only on demand (grasp,
    # walk) keeps its clip names when its generator or set changes.
    tag = kind if groups is None else "_".join((kind, *(group_key(g) for g in groups)))
    return library_dir() / f"features_{tag}_{feature_code_hash()}.npz"


def _load_cached(path: Path, names: list[str]) -> list[np.ndarray] | None:
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as npz:
            if [str(n) for n in npz["names"]] != names:
                return None
            lengths = npz["lengths"]
            return np.split(npz["frames"], np.cumsum(lengths)[:-1])
    except (OSError, KeyError, ValueError):
        return None


def _save_cached(path: Path, names: list[str], feats: list[np.ndarray]) -> None:
    write_npz(
        path,
        names=np.array(names, dtype=str),
        lengths=np.array([len(x) for x in feats]),
        frames=np.concatenate(feats),
    )


def clip_features(
    kind: str, groups: tuple[str, ...] | None = None
) -> tuple[list[str], list[np.ndarray], float]:
    """Names and ``(T_i, D)`` disc features of the clips of ``kind``, build seconds.

    Args:
        kind: ``"hand"`` or ``"body"``.
        groups: Library groups (default: the default groups,
            :data:`hoi_envs.motion.library.GROUPS`).

    Cached in memory and on disk (see the module docstring).
    """
    if kind not in PLAYBACK_ENVS:
        raise ValueError(f"kind must be one of {tuple(PLAYBACK_ENVS)}, got {kind!r}")
    key = kind if groups is None else f"{kind}:{'+'.join(groups)}"
    if key in _FEATURES:
        return _FEATURES[key]
    t0 = time.perf_counter()
    names = list_clips(kind, groups)
    path = _cache_path(kind, groups)
    feats = _load_cached(path, names)
    if feats is None:
        feats = [clip_disc_features(load_clip(n), kind) for n in names]
        _save_cached(path, names, feats)
    out = (names, feats, time.perf_counter() - t0)
    _FEATURES[key] = out
    return out


def demo_source(kind: str, history_len: int = 1) -> MotionDemoSource:
    """The demo sampler of ``kind`` (``"hand"`` or ``"body"``) over the default clips.

    Args:
        kind: Feature kind; ``"hand"`` uses HandPrior-v0's, ``"body"`` BodyPrior-v0's
            discriminator features.
        history_len: Frames before ``s'`` in a transition.

    Returns:
        A :class:`MotionDemoSource` whose ``sample(n, rng)`` returns
        ``(n, (history_len + 1) * D)`` float32 rows, oldest frame first.
    """
    names, feats, seconds = clip_features(kind)
    return MotionDemoSource(feats, history_len, names, build_seconds=seconds)


GRASP_DEMO_GROUPS: Final[tuple[str, ...]] = ("hand", "grasp")
"""Groups of :func:`hand_grasp_demo_source`: the synergy finger clips and the grasp clips."""


WALK_DEMO_GROUPS: Final[tuple[str, ...]] = ("body", "deepmimic", "walk")
"""Groups of :func:`body_walk_demo_source`: the default body clips and the goal-directed walks."""


def body_walk_demo_source(kind: str, history_len: int = 1) -> MotionDemoSource:
    """The body demo sampler over the default body clips and the goal-directed walks.

    The factory of body presets that learn to walk to their root targets
    (``demo_source_factory: hoi_envs.motion.demo:body_walk_demo_source``).

    Raises:
        ValueError: ``kind`` is not ``"body"``.
    """
    return _groups_demo_source(kind, "body", WALK_DEMO_GROUPS, history_len)


def hand_grasp_demo_source(kind: str, history_len: int = 1) -> MotionDemoSource:
    """The hand demo sampler over the finger clips and the grasp clips.

    The factory of hand presets that learn grasping
    (``demo_source_factory: hoi_envs.motion.demo:hand_grasp_demo_source``).

    Raises:
        ValueError: ``kind`` is not ``"hand"``.
    """
    return _groups_demo_source(kind, "hand", GRASP_DEMO_GROUPS, history_len)


def _groups_demo_source(
    kind: str, serves: str, groups: tuple[str, ...], history_len: int
) -> MotionDemoSource:
    """The demo sampler of ``groups`` for the prior ``serves``; an error for another kind."""
    if kind != serves:
        raise ValueError(f"the demo source over {'+'.join(groups)} serves the {serves} prior "
                         f"only, got kind {kind!r}")  # fmt: skip
    names, feats, seconds = clip_features(kind, groups)
    return MotionDemoSource(feats, history_len, names, build_seconds=seconds)
