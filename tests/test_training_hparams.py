"""HyperParams: every field documented and a CLI flag; bad values name the field."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from training import hparams as hp
from training.hparams import HyperParams


def test_every_field_has_help_and_a_flag_that_round_trips():
    parser = argparse.ArgumentParser()
    hp.add_arguments(parser)
    flags = {a.dest: a for a in parser._actions}
    for f in dataclasses.fields(HyperParams):
        assert len(f.metadata.get("help", "")) > 10, f"{f.name} is undocumented"
        assert f.name in flags, f"{f.name} has no flag"
    assert hp.from_args(parser.parse_args([])) == HyperParams()
    args = parser.parse_args(["--learning-rate", "0.01", "--n-steps", "8", "--no-stagger",
                              "--target-kl", "0.05", "--net-arch", "32", "--masked"])
    got = hp.from_args(args)
    assert (got.learning_rate, got.n_steps, got.stagger, got.target_kl, got.masked) == (
        0.01, 8, False, 0.05, True)
    assert got.hidden_layers == [32]
    assert hp.from_args(parser.parse_args(["--target-kl", "none"])).target_kl is None


@pytest.mark.parametrize("field, value", [
    ("learning_rate", 0.0), ("lr_schedule", "cosine"), ("n_steps", 1), ("batch_size", 0),
    ("gamma", 1.5), ("gae_lambda", -0.1), ("clip_range", 0), ("ent_coef", -1.0),
    ("max_grad_norm", 0.0), ("target_kl", -0.1), ("net_arch", "64,x"), ("activation", "gelu"),
    ("n_swarms", 0), ("frame", "polar"), ("n_stack", 0), ("masked", "yes"), ("threads", 0),
])
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}="):
        HyperParams(**{field: value})


def test_dict_round_trip_and_unknown_keys():
    params = HyperParams(n_stack=2, frame="relative")
    assert HyperParams.from_dict(params.as_dict()) == params
    with pytest.raises(ValueError, match="unknown hyper-parameter"):
        HyperParams.from_dict({"n_stak": 2})
