"""The mean of the last N samples of a fixed shape, without rebuilding an array each period.

The step decision averages the hands' positions and their admittance velocities over the
last step period (``sides.slave.site``): x̄ = (1/k) Σ_{i=1}^{k} x_{t−k+i}, k = min(t, N). A
``deque`` of the samples costs an array conversion of N small arrays every period;
:class:`SlidingWindow` keeps them in one preallocated (N, *shape) array, oldest first, and
shifts it by one sample per append. The mean is then ``np.mean`` of the same numbers in the
same order and layout as ``np.mean(deque, axis=0)``: the same bits (tested).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


class SlidingWindow:
    """The last ``length`` samples of shape ``shape``, oldest first, and their mean."""

    def __init__(self, length: int, shape: tuple[int, ...]) -> None:
        """An empty window of at most ``length`` (≥ 1) samples."""
        if length < 1:
            raise ValueError(f"SlidingWindow: length must be >= 1, got {length}")
        self._samples: np.ndarray = np.zeros((length, *shape))
        self._count: int = 0

    def __len__(self) -> int:
        """How many samples it holds (at most its length)."""
        return self._count

    def append(self, sample: ArrayLike) -> None:
        """Add ``sample`` as the newest; the oldest leaves a full window."""
        self._samples[:-1] = self._samples[1:]  # overlapping copy: numpy buffers it
        self._samples[-1] = sample
        self._count = min(self._count + 1, self._samples.shape[0])

    def mean(self) -> np.ndarray:
        """The mean of the samples held (axis 0); ValueError if empty. The sum over axis 0
        divided by the count: ``np.mean``'s own two operations (the same bits), without its
        wrapper's dispatch."""
        if self._count == 0:
            raise ValueError("SlidingWindow: the mean of no sample")
        held = self._samples[self._samples.shape[0] - self._count :]
        return np.add.reduce(held, axis=0) / self._count
