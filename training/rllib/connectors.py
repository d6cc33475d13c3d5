"""Batched connector pipelines for the env runners (imports ray; used by the recipe).

RLlib's default env-to-module pipeline reads each sub-env's last observation from its
episode and batches the items; its default module-to-env pipeline splits the module's
output into one item per sub-env, deep-copies and "unsquashes" each action, then batches
them again. With one robot per sub-env that is ~70 % of a step's time at 2,000 robots.
Here the module sees the vector env's observations as one (num_envs, D) tensor and hands
back (num_envs,) numpy columns, which the runner indexes per episode as before:

- env-to-module: :class:`BatchedObservations` (obs rows, in sub-env order, as a tensor);
- module-to-env: RLlib's ``GetActions`` (samples from ``action_dist_inputs`` when
  exploring, argmax otherwise) and ``TensorToNumpy``.

Valid for this recipe's module only: stateless (no LSTM, no time rank), one policy,
``Discrete`` actions (nothing to unsquash or clip).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.connectors.module_to_env import GetActions, TensorToNumpy
from ray.rllib.core.columns import Columns


class BatchedObservations(ConnectorV2):
    """Env-to-module: the latest observation of every sub-env, (num_envs, D) float32 tensor.

    Takes the runner's ``observations`` keyword (the vector env's rows just returned, in
    sub-env order) and falls back to each episode's last observation.
    """

    def __call__(self, *, rl_module: Any, batch: dict[str, Any], episodes: list[Any],
                 explore: bool | None = None, shared_data: dict | None = None,
                 **kwargs: Any) -> Any:
        obs = kwargs.get(Columns.OBS)
        if obs is None:
            obs = [episode.get_observations(-1) for episode in episodes]
        batch[Columns.OBS] = torch.from_numpy(np.ascontiguousarray(np.stack(obs),
                                                                   dtype=np.float32))
        return batch


def env_to_module(env: Any = None, spaces: Any = None, device: Any = None) -> list[ConnectorV2]:
    """``config.env_runners(env_to_module_connector=...)``: the batched observations."""
    return [BatchedObservations()]


def module_to_env(env: Any = None, spaces: Any = None) -> list[ConnectorV2]:
    """``config.env_runners(module_to_env_connector=...)``: actions as (num_envs,) arrays."""
    return [GetActions(), TensorToNumpy()]
