"""Shared argument checks for the metric functions: shapes, emptiness, finiteness.

Every metric validates its inputs with these helpers so that a wrong argument fails with
one consistent message: the argument's name, the shape it had and the shape expected.
"""

from __future__ import annotations

import numpy as np


def as_array(value: object, name: str, *, shape: str, ndims: tuple[int, ...]) -> np.ndarray:
    """Converts ``value`` to a float64 array and checks its rank, emptiness and finiteness.

    Args:
        value: Array-like input.
        name: Argument name, used in the error message.
        shape: Human-readable expected shape, e.g. ``"(T, N, 3)"``.
        ndims: Accepted numbers of dimensions.

    Returns:
        The input as a float64 array.

    Raises:
        ValueError: If the rank is not one of ``ndims``, the array is empty or it holds
            non-finite values.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape {shape}: {exc}") from None
    if arr.ndim not in ndims:
        raise ValueError(f"{name} must have shape {shape}, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty; expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got NaN or inf in an array of {arr.shape}")
    return arr


def check_last_dim(arr: np.ndarray, name: str, size: int, *, shape: str) -> None:
    """Raises ValueError unless the last axis of ``arr`` has length ``size``."""
    if arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape {shape}, got shape {arr.shape}")


def check_positive(value: float, name: str) -> float:
    """Returns ``value`` as a float, raising ValueError unless it is finite and > 0."""
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value}")
    return value


def check_non_negative(value: float, name: str) -> float:
    """Returns ``value`` as a float, raising ValueError unless it is finite and >= 0."""
    value = float(value)
    if not np.isfinite(value) or value < 0.0:
        raise ValueError(f"{name} must be a non-negative finite number, got {value}")
    return value


def points_by_frame(value: object, name: str) -> np.ndarray:
    """Returns points as a ``(T, N, 3)`` array, accepting a single frame ``(N, 3)``.

    Raises:
        ValueError: If the input is not ``(N, 3)`` or ``(T, N, 3)``, or is empty.
    """
    arr = as_array(value, name, shape="(N, 3) or (T, N, 3)", ndims=(2, 3))
    check_last_dim(arr, name, 3, shape="(N, 3) or (T, N, 3)")
    if arr.shape[-2] == 0:
        raise ValueError(f"{name} must hold at least one point per frame, got {arr.shape}")
    return arr[None] if arr.ndim == 2 else arr
