"""The per-agent objects a ParallelEnv step hands out, taken again once nothing else holds them.

Each step of :class:`swarm_env.pettingzoo_env.SwarmParallelEnv` gives every agent an
observation row ((obs_dim,) float32), an action-mask row ((9,) int8) and an info dict
``{"action_mask": that row, "moved": bool, "blocked": bool}``. Making those 3 N objects
every step, and freeing the previous step's, was most of the env layer's cost (about
1 us an agent on a 2-core AMD EPYC, LLVM znver1, no AVX-512, CPython 3.11). A :class:`StepObjects` holds one
whole set, over all N agents: an (N, obs_dim) buffer and its N row views, an (N, 9) int8
buffer and its N row views, and N info dicts. :meth:`StepObjectPool.take` returns a set
of which no object is referred to from outside the pool, so writing the new step into it
changes nothing any caller can see; when every set is held it makes a new one.

"Referred to" is CPython's reference count: a set is taken again only when each of its
objects has the count it had when the set was made. That sees everything that holds an
object (a dict, list or variable, a memoryview, ``torch.as_tensor``/``torch.from_numpy``
of a row) and every numpy view derived from a row (numpy makes the buffer its base, so
the buffer's count rises). It does not see a raw address kept without the object
(``ndarray.ctypes.data``), which is unsafe with any array that may be freed.

An info dict a caller changed and let go (a key added, removed or replaced) is made
whole again when its set is taken: the three keys, nothing else.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from sys import getrefcount
from typing import Any

import numpy as np

from .directions import N_ACTIONS

INFO_KEYS: tuple[str, str, str] = ("action_mask", "moved", "blocked")
"""The keys of each agent's info dict."""


class StepObjects:
    """One step's per-agent objects over all N agents (row i = agent i).

    ``obs``: (N, obs_dim) float32 buffer; ``obs_rows``: its N row views. ``mask``: (N, 9)
    int8 buffer; ``mask_rows``: its N row views. ``infos``: N dicts, ``infos[i]["action_mask"]
    is mask_rows[i]``.
    """

    __slots__ = ("_made_counts", "infos", "mask", "mask_rows", "obs", "obs_rows")

    def __init__(self, n_agents: int, obs_dim: int) -> None:
        self.obs = np.zeros((n_agents, obs_dim), dtype=np.float32)
        self.obs_rows: list[np.ndarray] = list(self.obs)
        self.mask = np.zeros((n_agents, N_ACTIONS), dtype=np.int8)
        self.mask_rows: list[np.ndarray] = list(self.mask)
        self.infos: list[dict[str, Any]] = [
            {"action_mask": m, "moved": False, "blocked": False} for m in self.mask_rows]
        self._made_counts = tuple(self._counts())

    def _counts(self) -> Iterator[int]:
        """Reference counts, one group at a time: the two buffers', then the most of any
        info dict's, observation row's and mask row's."""
        yield getrefcount(self.obs)
        yield getrefcount(self.mask)
        yield max(map(getrefcount, self.infos), default=0)
        yield max(map(getrefcount, self.obs_rows), default=0)
        yield max(map(getrefcount, self.mask_rows), default=0)

    def unreferenced(self) -> bool:
        """Whether nothing outside this set refers to its buffers, rows or dicts: every
        group of ``_counts`` as when the set was made (a held set is seen at the first group
        that is not, and the rest are not counted).

        A mask row whose dict entry a caller replaced counts one less, never more, so
        it does not make a held set look free (``fill_infos`` puts the row back)."""
        return all(now == made for now, made in zip(self._counts(), self._made_counts))

    def fill_infos(self, rows: Sequence[int] | None, moved: list[bool],
                   blocked: list[bool]) -> list[dict[str, Any]]:
        """Write ``moved`` and ``blocked`` into the info dicts of ``rows`` (None: all N, in
        order) and return those dicts, each holding exactly the three ``INFO_KEYS``."""
        if rows is None:
            infos, masks = self.infos, self.mask_rows
        else:
            infos = list(map(self.infos.__getitem__, rows))
            masks = list(map(self.mask_rows.__getitem__, rows))
        for info, mask, did_move, was_blocked in zip(infos, masks, moved, blocked):
            info["action_mask"] = mask
            info["moved"] = did_move
            info["blocked"] = was_blocked
        whole = len(INFO_KEYS)
        if max(map(len, infos), default=whole) != whole:  # a caller added keys to a dict
            for info, mask in zip(infos, masks):              # it let go
                if len(info) != whole:
                    values = (mask, info["moved"], info["blocked"])
                    info.clear()
                    info.update(zip(INFO_KEYS, values))
        return infos

    def rows_of(self, rows: Sequence[int] | None) -> list[np.ndarray]:
        """The observation row views of ``rows`` (None: all N, in order)."""
        return self.obs_rows if rows is None else list(map(self.obs_rows.__getitem__, rows))


class StepObjectPool:
    """Up to ``keep`` :class:`StepObjects` of one env; ``take`` gives one nothing else holds.

    ``keep`` = 2 covers the usual loop: the caller holds the previous step's dicts while
    the next step is written. A caller that keeps more gets a new set each step (what
    every step cost before the pool); the oldest held set then leaves the pool and is
    the caller's alone. ``made`` counts the sets made.
    """

    def __init__(self, n_agents: int, obs_dim: int, keep: int = 2) -> None:
        if keep < 1:
            raise ValueError(f"keep={keep!r} is invalid: allowed an int >= 1")
        self.n_agents = n_agents
        self.obs_dim = obs_dim
        self.keep = keep
        self.made = 0
        self._sets: list[StepObjects] = []

    def take(self) -> StepObjects:
        """A set no caller refers to, least recently taken first; it becomes the most
        recently taken."""
        for i, objects in enumerate(self._sets):
            if objects.unreferenced():
                self._sets.append(self._sets.pop(i))
                return objects
        objects = StepObjects(self.n_agents, self.obs_dim)
        self.made += 1
        self._sets.append(objects)
        if len(self._sets) > self.keep:
            del self._sets[0]
        return objects

    def clear(self) -> None:
        """Let every set go (the caller's references stay valid)."""
        self._sets.clear()
