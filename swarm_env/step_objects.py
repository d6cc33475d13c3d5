"""The objects a ParallelEnv step hands out, taken again once nothing else holds them.

Each step of :class:`swarm_env.pettingzoo_env.SwarmParallelEnv` returns five dicts keyed
by agent (observations, rewards, terminations, truncations, infos) and gives every agent
an observation row ((obs_dim,) float32), an action-mask row ((9,) int8) and an info dict
``{"action_mask": that row, "moved": bool, "blocked": bool}``. Making those 3 N objects
and five dicts entry by entry every step, and freeing the previous step's, was most of
the env layer's cost (about 1.6 ms a step at N = 2,000 on a 2-core AMD EPYC, LLVM
znver1, no AVX-512, CPython 3.11). A :class:`StepObjects` holds one whole set over all N
agents: an (N, obs_dim) buffer and its N row views, an (N, 9) int8 buffer and its N row
views, N info dicts, and private templates of the five dicts, of which each step hands
out copies (``dict.copy`` is a few us). :meth:`StepObjectPool.take` returns a set of
which no object is referred to from outside the pool, so writing the new step into it
changes nothing any caller can see; when every set is held it makes a new one.

"Referred to" is CPython's reference count (read by :mod:`swarm_env.refcounts`): a set is
taken again only when none of its objects has a higher count than when the set was last
filled. That sees everything that holds an object (a handed-out dict, a list or variable,
a memoryview, ``torch.as_tensor``/``torch.from_numpy`` of a row) and every numpy view
derived from a row (numpy makes the buffer its base, so the buffer's count rises). It
does not see a raw address kept without the object (``ndarray.ctypes.data``), which is
unsafe with any array that may be freed.

The five dicts are the caller's to change: they are copies. An info dict a caller changed
and let go (any change: a key added, removed, renamed or moved, a value replaced) is made
whole before its set is taken again, and the set is then counted again, so an action-mask
row the caller took out of it and kept (replacing the entry) counts as held. CPython gives
a dict a new version at every change (``refcounts.RAW_VERSIONS``), so the changed ones are
found among the N in one pass; a fill then writes into the info dicts only the ``moved``
and ``blocked`` values that differ from what they hold. Where versions cannot be read,
every dict is made whole each time a set is taken.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .directions import N_ACTIONS
from .refcounts import HIGHER, SAME, WatchedObjects

StepDicts = tuple[dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
                  dict[str, dict[str, Any]]]
"""(observations, rewards, terminations, truncations, infos), each keyed by agent."""


class KeyedTemplates:
    """The templates the sets of one pool share, keyed by the step's agents: ``zero_rewards``
    (every agent 0.0) and ``no_flags`` (every agent False), and ``keys``, a copy of the
    agents they are keyed by (None before the first :meth:`key`). Shared, since they depend
    on the keys alone: at 1,000,000 agents each dict is about 40 MB."""

    __slots__ = ("keys", "no_flags", "zero_rewards")

    def __init__(self) -> None:
        self.keys: list[str] | None = None
        self.zero_rewards: dict[str, float] = {}
        self.no_flags: dict[str, bool] = {}

    def key(self, keys: list[str]) -> list[str]:
        """The templates' own copy of ``keys``: a new one, with new templates, when ``keys``
        differ from the last (a set whose own templates are keyed by another copy keys them
        anew)."""
        if self.keys is None or keys != self.keys:
            self.keys = list(keys)
            self.zero_rewards = dict.fromkeys(keys, 0.0)
            self.no_flags = dict.fromkeys(keys, False)
        return self.keys


class StepObjects:
    """One step's per-agent objects over all N agents (row i = agent i).

    ``obs``: (N, obs_dim) float32 buffer; ``obs_rows``: its N row views. ``mask``: (N, 9)
    int8 buffer; ``mask_rows``: its N row views. ``infos``: N dicts, ``infos[i]["action_mask"]
    is mask_rows[i]``. The set's own templates of the observation and info dicts, and the
    pool's ``templates`` of the others (:class:`KeyedTemplates`), are keyed by the step's
    agents; each fill hands out copies of them (``dict.copy`` of a template is a few us at
    N = 2,000, a dict built entry by entry about 0.2 ms), so a caller never holds, nor can
    change, a dict the set reuses.
    """

    __slots__ = ("_blocked_held", "_info_versions", "_infos_made", "_keyed_by", "_made",
                 "_moved_held", "_observations", "_per_agent_infos", "_templates", "_watched",
                 "_watched_infos", "infos", "mask", "mask_rows", "obs", "obs_rows")

    def __init__(self, n_agents: int, obs_dim: int,
                 templates: KeyedTemplates | None = None) -> None:
        self.obs = np.zeros((n_agents, obs_dim), dtype=np.float32)
        self.obs_rows: list[np.ndarray] = list(self.obs)
        self.mask = np.zeros((n_agents, N_ACTIONS), dtype=np.int8)
        self.mask_rows: list[np.ndarray] = list(self.mask)
        self.infos: list[dict[str, Any]] = [
            {"action_mask": m, "moved": False, "blocked": False} for m in self.mask_rows]
        self._templates = KeyedTemplates() if templates is None else templates
        self._keyed_by: list[str] | None = None  # the templates' keys this set's are keyed by
        self._observations: dict[str, np.ndarray] = {}
        self._per_agent_infos: dict[str, dict[str, Any]] = {}
        # the buffers first: a held set is most often seen at one of them
        self._watched = WatchedObjects([self.obs, self.mask, *self.obs_rows, *self.mask_rows])
        self._watched_infos = WatchedObjects(self.infos)
        # what each info dict holds, and its version, as this set last wrote it
        self._moved_held = np.zeros(n_agents, dtype=bool)
        self._blocked_held = np.zeros(n_agents, dtype=bool)
        self._info_versions = self._watched_infos.dict_versions()
        self._made = self._watched.counts()
        self._infos_made = self._watched_infos.counts()

    def state(self) -> int:
        """``refcounts.HIGHER`` if something outside refers to an object of this set, else
        ``SAME`` (as when last filled) or ``LOWER`` (a caller replaced or removed an info
        dict's mask, and :meth:`unreferenced` has not yet made that dict whole)."""
        rows = self._watched.compare(self._made)
        if rows == HIGHER:
            return HIGHER
        infos = self._watched_infos.compare(self._infos_made)
        return infos if infos != SAME else rows

    def unreferenced(self) -> bool:
        """Whether nothing outside this set refers to its buffers, rows or info dicts. An
        info dict a caller changed and let go is made whole first (so a mask row the caller
        took out of it and kept then counts as held)."""
        if self.state() == HIGHER:
            return False
        if self._restore_changed_infos():
            return self.state() != HIGHER
        return True

    def fill(self, keys: list[str], rows: np.ndarray | None, obs: np.ndarray,
             mask: np.ndarray, moved: np.ndarray, blocked: np.ndarray, rewards: list[float],
             terminated: np.ndarray, truncated: np.ndarray) -> StepDicts:
        """Write one step into this set and return its five dicts, keyed by ``keys`` (the
        agents of ``rows``, (K,) int64 ascending; None: all N, in order).

        ``obs`` (N, obs_dim) and ``mask`` (N, 9) are over all N agents; ``moved``,
        ``blocked``, ``terminated`` and ``truncated`` ((K,) bool arrays) and ``rewards`` are
        over ``keys``. Nothing outside may hold this set, and its changed info dicts must
        have been made whole: :meth:`unreferenced` is True (as :meth:`StepObjectPool.take`
        makes sure)."""
        np.copyto(self.obs, obs)
        np.copyto(self.mask, mask)  # bool -> int8: 0 or 1
        self._write_flags(rows, moved, blocked)
        templates = self._templates
        shared_keys = templates.key(keys)
        if self._keyed_by is not shared_keys:
            self._key_templates(shared_keys, rows)
            # counted before any copy is made: no local refers to a watched object here
            self._made = self._watched.counts()
            self._infos_made = self._watched_infos.counts()
        reward_dict = templates.zero_rewards.copy()
        reward_dict.update(zip(keys, rewards))
        return (self._observations.copy(), reward_dict,
                _flag_dict(templates.no_flags, keys, terminated),
                _flag_dict(templates.no_flags, keys, truncated), self._per_agent_infos.copy())

    def _restore_changed_infos(self) -> bool:
        """Make whole the info dicts changed since this set last wrote them (all of them
        where dict versions cannot be read), with the values they held; whether any was."""
        versions = self._watched_infos.dict_versions()
        if versions is None or self._info_versions is None:
            changed: Sequence[int] = range(len(self.infos))
        else:
            changed = np.flatnonzero(versions != self._info_versions).tolist()
        for i in changed:
            info = self.infos[i]
            info.clear()
            info["action_mask"] = self.mask_rows[i]
            info["moved"] = bool(self._moved_held[i])
            info["blocked"] = bool(self._blocked_held[i])
        if len(changed):
            self._info_versions = self._watched_infos.dict_versions()
        return len(changed) > 0

    def _write_flags(self, rows: np.ndarray | None, moved: np.ndarray,
                     blocked: np.ndarray) -> None:
        """Write the step's ``moved`` and ``blocked`` into the info dicts of ``rows`` where
        they differ from what those hold."""
        for name, values, held in (("moved", moved, self._moved_held),
                                   ("blocked", blocked, self._blocked_held)):
            differ = np.flatnonzero(values != (held if rows is None else held[rows]))
            agents = differ if rows is None else rows[differ]
            for i, value in zip(agents.tolist(), values[differ].tolist()):
                self.infos[i][name] = value
            held[agents] = values[differ]
        self._info_versions = self._watched_infos.dict_versions()

    def _key_templates(self, keys: list[str], rows: np.ndarray | None) -> None:
        """Key this set's templates by ``keys`` (the pool's templates' copy): the rows and
        info dicts of ``rows``."""
        chosen = None if rows is None else rows.tolist()
        self._observations = dict(zip(keys, self.obs_rows if chosen is None
                                      else map(self.obs_rows.__getitem__, chosen)))
        self._per_agent_infos = dict(zip(keys, self.infos if chosen is None
                                         else map(self.infos.__getitem__, chosen)))
        self._keyed_by = keys


def _flag_dict(no_flags: dict[str, bool], keys: list[str], flags: np.ndarray) -> dict[str, bool]:
    """{agent: flag}: a copy of the all-False template, the few True entries set one by one."""
    out = no_flags.copy()
    for i in np.flatnonzero(flags).tolist():
        out[keys[i]] = True
    return out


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
        self._templates = KeyedTemplates()

    def take(self) -> StepObjects:
        """A set no caller refers to, least recently taken first; it becomes the most
        recently taken."""
        for i, objects in enumerate(self._sets):
            if objects.unreferenced():
                self._sets.append(self._sets.pop(i))
                return objects
        objects = StepObjects(self.n_agents, self.obs_dim, self._templates)
        self.made += 1
        self._sets.append(objects)
        if len(self._sets) > self.keep:
            del self._sets[0]
        return objects

    def clear(self) -> None:
        """Let every set go, and the shared templates (the caller's references stay valid)."""
        self._sets.clear()
        self._templates = KeyedTemplates()
