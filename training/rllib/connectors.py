"""Batched connector pipelines for the env runners (imports ray; used by the recipe).

RLlib's default env-to-module pipeline reads each sub-env's last observation from its
episode and batches the items; its default module-to-env pipeline splits the module's
output into one item per sub-env, deep-copies and "unsquashes" each action, then batches
them again. With one robot per sub-env that is ~70 % of a step's time at 2,000 robots.
Here the module sees the vector env's observations as one (num_envs, D) tensor and hands
back (num_envs,) numpy columns, which the runner indexes per episode as before:

- env-to-module: :class:`BatchedObservations` (obs rows, in sub-env order, as a tensor);
- module-to-env: RLlib's ``GetActions`` (samples from ``action_dist_inputs`` when
  exploring, argmax otherwise) and ``TensorToNumpy``;
- learner: :class:`PPOTrainBatch`, PPO's whole default learner pipeline
  (``AddOneTsToEpisodesAndTruncate`` ... ``GeneralAdvantageEstimation``) as one pass
  over the episodes' arrays; the same train batch, to the value.

Valid for this recipe's module only: stateless (no LSTM, no time rank), one policy,
``Discrete`` actions (nothing to unsquash or clip).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.connectors.module_to_env import GetActions, TensorToNumpy
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.evaluation.postprocessing import Postprocessing
from ray.rllib.utils.numpy import convert_to_numpy
from ray.rllib.utils.postprocessing.value_predictions import compute_value_targets
from ray.rllib.utils.torch_utils import convert_to_torch_tensor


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


def _chunk(buffer: Any, n: int, getter: Any) -> np.ndarray:
    """The first ``n`` items of an episode buffer after its lookback ((n, ...) array)."""
    if buffer.finalized and isinstance(buffer.data, np.ndarray):
        return buffer.data[buffer.lookback:buffer.lookback + n]
    return np.asarray(getter(slice(0, n)))


class PPOTrainBatch(ConnectorV2):
    """Learner: PPO's train batch of single-agent episode chunks, in one pass.

    RLlib's default PPO learner pipeline (``AddOneTsToEpisodesAndTruncate``,
    ``AddObservationsFromEpisodesToBatch``, ``AddColumnsFromEpisodesToTrainBatch``,
    ``BatchIndividualItems``, ``NumpyToTensor``, ``GeneralAdvantageEstimation``) adds
    each episode's columns item by item (~10 us per episode and per sample at 2,000
    robots). This piece builds the same batch from the episodes' arrays with one
    concatenation per column and index arithmetic: every chunk of L steps gives L + 1
    rows (its L steps and one artificial bootstrap step repeating its last observation,
    action and model outputs, reward 0, ``loss_mask`` False); ``terminateds`` /
    ``truncateds`` are set at the chunk's last real step (an unfinished chunk counts as
    truncated); value predictions of every row, RLlib's ``compute_value_targets`` and
    standardised advantages follow. The episodes are not modified (RLlib's pieces extend
    them by that step; so ``num_env_steps_trained`` counts L, not L + 1, per chunk).

    Valid for one stateless module (``DEFAULT_MODULE_ID``), single-agent episodes with
    at least one step each.
    """

    def __init__(self, input_observation_space: Any = None, input_action_space: Any = None,
                 *, gamma: float, lambda_: float) -> None:
        super().__init__(input_observation_space, input_action_space)
        self.gamma = float(gamma)
        self.lambda_ = float(lambda_)

    def __call__(self, *, rl_module: Any, batch: dict[str, Any], episodes: list[Any],
                 explore: bool | None = None, shared_data: dict | None = None,
                 **kwargs: Any) -> Any:
        module = rl_module[DEFAULT_MODULE_ID]
        if module.is_stateful():
            raise ValueError("PPOTrainBatch is for stateless modules: allowed RLlib's "
                             "default learner pipeline for a recurrent one")
        lens = np.array([len(e) for e in episodes], dtype=np.int64)  # (E,)
        if len(lens) == 0 or lens.min() < 1:
            raise ValueError("PPOTrainBatch: every episode chunk needs >= 1 step")
        rows = lens + 1
        starts = np.concatenate([[0], np.cumsum(rows)[:-1]])  # first row of each chunk
        offsets = np.concatenate([[0], np.cumsum(lens)[:-1]])  # its first raw step
        episode_of = np.repeat(np.arange(len(lens)), rows)  # (R,)
        within = np.arange(int(rows.sum())) - starts[episode_of]
        take = offsets[episode_of] + np.minimum(within, lens[episode_of] - 1)
        last, extra = starts + lens - 1, starts + lens
        terminated = np.array([bool(e.is_terminated) for e in episodes])
        truncated = np.array([bool(e.is_truncated) for e in episodes])

        out: dict[str, np.ndarray] = {}
        out[Columns.LOSS_MASK] = np.ones(len(take), dtype=bool)
        out[Columns.LOSS_MASK][extra] = False
        out[Columns.TERMINATEDS] = np.zeros(len(take), dtype=bool)
        out[Columns.TERMINATEDS][last] = terminated
        out[Columns.TRUNCATEDS] = np.zeros(len(take), dtype=bool)
        out[Columns.TRUNCATEDS][last] = truncated | ~terminated  # unfinished: truncated
        out[Columns.OBS] = np.concatenate(
            [_chunk(e.observations, n + 1, e.get_observations) for e, n in zip(episodes, lens)])
        out[Columns.ACTIONS] = np.concatenate(
            [_chunk(e.actions, n, e.get_actions) for e, n in zip(episodes, lens)])[take]
        rewards = np.concatenate(
            [_chunk(e.rewards, n, e.get_rewards) for e, n in zip(episodes, lens)])[take]
        rewards[extra] = 0.0
        out[Columns.REWARDS] = rewards
        for key in episodes[0].extra_model_outputs:
            if key in out or key in (Columns.STATE_IN, Columns.STATE_OUT):
                continue
            out[key] = np.concatenate(
                [_chunk(e.extra_model_outputs[key], n,
                        lambda idx, e=e, key=key: e.get_extra_model_outputs(key, idx))
                 for e, n in zip(episodes, lens)])[take]

        device = next(module.parameters()).device
        tensors = convert_to_torch_tensor(out, device=device)
        with torch.no_grad():
            values = convert_to_numpy(module.compute_values(tensors))
        targets = compute_value_targets(
            values=values, rewards=convert_to_numpy(tensors[Columns.REWARDS]),
            terminateds=convert_to_numpy(tensors[Columns.TERMINATEDS]),
            truncateds=convert_to_numpy(tensors[Columns.TRUNCATEDS]),
            gamma=self.gamma, lambda_=self.lambda_)
        advantages = targets - values
        advantages = (advantages - advantages.mean()) / max(1e-4, advantages.std())
        tensors.update(convert_to_torch_tensor(
            {Postprocessing.ADVANTAGES: advantages, Postprocessing.VALUE_TARGETS: targets},
            device=device))
        batch[DEFAULT_MODULE_ID] = tensors
        if shared_data is not None:
            shared_data["_added_loss_mask_for_valid_episode_ts"] = True
        return batch


def learner(input_observation_space: Any = None, input_action_space: Any = None, *,
            gamma: float, lambda_: float) -> list[ConnectorV2]:
    """``config.training(learner_connector=partial(learner, gamma=.., lambda_=..))``."""
    return [PPOTrainBatch(input_observation_space, input_action_space, gamma=gamma,
                          lambda_=lambda_)]
