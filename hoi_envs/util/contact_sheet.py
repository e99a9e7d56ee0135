"""Contact sheets: a few evenly spaced frames of a clip tiled into one labelled image.

:func:`contact_sheet` tiles a clip held in memory; :class:`ContactSheet` builds the same
sheet from a stream of frames (as a render produces them) while holding only a bounded
number of half-size tiles, so that a long render needs no list of its frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np

__all__ = ["KEEP_PER_TILE", "ContactSheet", "contact_sheet"]

KEEP_PER_TILE: Final[int] = 4
"""Tiles a :class:`ContactSheet` holds per grid cell: a bound on memory (12 cells of
320x240 tiles: 11 MB) that keeps each shown frame within 1/48 of the clip of its ideal."""


def _tile(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    import cv2

    return cv2.resize(frame, size, interpolation=cv2.INTER_AREA)


def _tile_sheet(tiles: Sequence[tuple[int, np.ndarray]], fps: float,
                grid: tuple[int, int]) -> np.ndarray:  # fmt: skip
    """``(frame index, tile)`` pairs laid out row by row, each labelled with its time."""
    import cv2

    rows, cols = grid
    th, tw = tiles[0][1].shape[:2]
    sheet = np.full((rows * th, cols * tw, 3), 255, dtype=np.uint8)
    for k, (i, tile) in enumerate(tiles):
        tile = tile.copy()  # the label is drawn on a copy: a tile may be shown twice
        cv2.putText(tile, f"t={i / fps:.1f}s", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (0, 0, 0), 2, cv2.LINE_AA)  # fmt: skip
        cv2.putText(tile, f"t={i / fps:.1f}s", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (255, 255, 255), 1, cv2.LINE_AA)  # fmt: skip
        r, c = divmod(k, cols)
        sheet[r * th : (r + 1) * th, c * tw : (c + 1) * tw] = tile
    return sheet


def contact_sheet(frames: Sequence[np.ndarray], fps: float, grid: tuple[int, int]) -> np.ndarray:
    """Evenly spaced frames of a whole clip tiled into one image (half size), labelled.

    Args:
        frames: The clip's ``(H, W, 3)`` uint8 frames.
        fps: Frame rate (Hz) of the labels' times.
        grid: Rows and columns of the sheet.
    """
    rows, cols = grid
    idx = np.linspace(0, len(frames) - 1, rows * cols).round().astype(int)
    h, w = frames[0].shape[:2]
    return _tile_sheet([(int(i), _tile(frames[i], (w // 2, h // 2))) for i in idx], fps, grid)


class ContactSheet:
    """A contact sheet built from a stream of frames of unknown length, holding a few tiles.

    Every ``stride``-th frame is kept as a half-size tile, and the latest frame; when more
    than ``keep_per_tile`` tiles per grid cell are kept, the stride doubles and every
    other kept tile is dropped. :meth:`image` then shows, for each of the grid's evenly
    spaced frame indices over the whole stream, the kept tile nearest to it (the first and
    last frames exactly), labelled with its own time. At most ``keep_per_tile * rows *
    cols + 1`` tiles are held, whatever the stream's length.

    Args:
        grid: Rows and columns of the sheet.
        keep_per_tile: Tiles held per grid cell; a shown frame is less than
            ``len / (keep_per_tile cells)`` frames from its ideal index.

    Raises:
        ValueError: If ``keep_per_tile`` is below 1.
    """

    def __init__(self, grid: tuple[int, int], keep_per_tile: int = KEEP_PER_TILE) -> None:
        if keep_per_tile < 1:
            raise ValueError(f"keep_per_tile must be >= 1, got {keep_per_tile}")
        self.grid = grid
        self.capacity = keep_per_tile * grid[0] * grid[1]
        self.count = 0
        self.stride = 1
        self._kept: dict[int, np.ndarray] = {}
        self._last: tuple[int, np.ndarray] | None = None  # latest frame, full size
        self._size: tuple[int, int] | None = None

    @property
    def held(self) -> int:
        """Number of frames held now (tiles, and the latest frame)."""
        return len(self._kept) + (self._last is not None)

    def add(self, frame: np.ndarray) -> None:
        """Offer the next frame ``(H, W, 3)`` of the stream (it is not modified)."""
        if self._size is None:
            h, w = frame.shape[:2]
            self._size = (max(w // 2, 1), max(h // 2, 1))
        i = self.count
        self.count += 1
        if i % self.stride == 0:
            self._kept[i] = _tile(frame, self._size)
            if len(self._kept) > self.capacity:
                self.stride *= 2
                self._kept = {k: v for k, v in self._kept.items() if k % self.stride == 0}
        self._last = None if i in self._kept else (i, frame)

    def picks(self) -> list[tuple[int, np.ndarray]]:
        """``(frame index, tile)`` per grid cell: the held frame nearest to each even spacing.

        Raises:
            ValueError: If no frame was added.
        """
        if self.count == 0:
            raise ValueError("the contact sheet has no frames")
        held = dict(self._kept)
        if self._last is not None:
            held[self._last[0]] = _tile(self._last[1], self._size)
        keys = np.array(sorted(held))
        want = np.linspace(0, self.count - 1, self.grid[0] * self.grid[1])
        nearest = keys[np.abs(keys[None, :] - want[:, None]).argmin(axis=1)]
        return [(int(i), held[int(i)]) for i in nearest]

    def image(self, fps: float) -> np.ndarray:
        """The sheet (rows x cols half-size tiles), each tile labelled with its time."""
        return _tile_sheet(self.picks(), fps, self.grid)
