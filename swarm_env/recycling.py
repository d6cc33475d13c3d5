"""A step's big output arrays, reused once nobody holds them.

An array above glibc's mmap threshold (at most 32 MiB) is new memory every time: the kernel
maps fresh pages, zeroes them as they are first written, and unmaps them when the array is
freed. At 1,000,000 agents a step's observation array is 120 MB (30 float32 columns) and
its 7 reward terms 28 MB; handing out new ones every step cost 10 % of the step on this
project's 2-core AMD EPYC (znver3), one thread (``swarm bench-versions``, the two versions
alternating in one process). Below the threshold malloc reuses freed memory itself.

:class:`Recycler` hands out the array it handed out last when no one else holds a
reference to it (a view holds its base, and so does anything that shares its memory through
the buffer protocol: a memoryview, ``torch.from_numpy``), else a new one. So an array a
caller keeps is never written again, and one it dropped comes back. Reference counts are
CPython's; elsewhere (and on a free-threaded build, whose counts are not exact) every array
is new.
"""

from __future__ import annotations

import sys
import sysconfig

import numpy as np

RECYCLES = (sys.implementation.name == "cpython"
            and not sysconfig.get_config_var("Py_GIL_DISABLED"))
"""Whether this interpreter's reference counts let a :class:`Recycler` reuse arrays."""
MIN_BYTES = 1 << 22
"""Arrays smaller than this (4 MiB) are always new: malloc reuses their memory itself (and
at 100,000 agents, a 12 MB observation array, recycling measured no faster: 0.995 x)."""


def recycles(shape: tuple[int, ...], dtype: type | np.dtype) -> bool:
    """Whether a :class:`Recycler` for arrays of ``shape`` and ``dtype`` should reuse them:
    on an interpreter that can tell (``RECYCLES``), for arrays of ``MIN_BYTES`` or more."""
    return RECYCLES and int(np.prod(shape)) * np.dtype(dtype).itemsize >= MIN_BYTES


class Recycler:
    """Hands out arrays of one use (an observation, a step's reward terms), reusing one of the
    last ``slots`` it handed out when only this recycler holds it (``enabled``; else every
    array is new). Two slots: an RL loop's ``obs = swarm.step(actions)[0]`` still holds step
    t's array while step t + 1 runs, and has dropped step t - 1's."""

    def __init__(self, enabled: bool, slots: int = 2) -> None:
        self.enabled = enabled
        self._held: list[np.ndarray] = [np.empty(0)]
        self._free = self._count(0)  # the count of an array only this recycler holds
        self._held = []
        self._slots = slots

    def __getstate__(self) -> dict[str, object]:
        """A copy or a pickle holds no arrays (a swarm's pickle need not carry 240 MB of
        spare observations)."""
        return {**self.__dict__, "_held": []}

    def _count(self, k: int) -> int:
        # The same expression, from the same place, as the probe in __init__ (an interpreter
        # that borrows references on its stack borrows alike here and there).
        return sys.getrefcount(self._held[k])

    def free(self) -> list[int]:
        """The slots whose array is held by this recycler only."""
        return [k for k in range(len(self._held)) if self._count(k) == self._free]

    def take(self, shape: tuple[int, ...], dtype: type | np.dtype, zero: bool) -> np.ndarray:
        """An array of ``shape`` and ``dtype``, all zeros where ``zero`` (else its contents
        are undefined): one of the last ones handed out where nobody else holds it, else new
        (which takes the place of the oldest)."""
        if not self.enabled:
            return np.zeros(shape, dtype) if zero else np.empty(shape, dtype)
        for k in self.free():
            array = self._held[k]
            if array.shape == shape and array.dtype == dtype:
                self._held.append(self._held.pop(k))  # the newest now
                if zero:
                    array.fill(0)
                return array
            del array  # a local reference would count
        array = np.zeros(shape, dtype) if zero else np.empty(shape, dtype)
        self._held.append(array)
        if len(self._held) > self._slots:
            del self._held[0]
        return array
