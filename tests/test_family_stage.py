"""Stages family@<env> and transfer_family@<env>-<method>: normalisation, paths, input checks, the claim."""

from __future__ import annotations

import dataclasses
import json

import jax.numpy as jnp
import numpy as np
import pytest

from evil.contract import FAILS, HOLDS, NOT_RUN
from evil.envs import gridworld, make_env
from evil.families import describe, make_family
from evil.io import FileFormatError
from evil.params import load_config
from pipeline import transfer_family
from pipeline.claims import Evidence, _family_claim
from pipeline.family import paths_of, rows_of


def test_each_member_is_normalised_against_its_own_references():
    family = make_family(make_env("reacher"), dataclasses.replace(load_config().families.reacher, members=3), "test")
    rows = rows_of(
        "transfer_family", "reacher", "evil", "test", family, 2, [1.0, 1.0, 3.0], [2.0, 1.5, 5.0], [0, 0.5, 1]
    )
    assert [r["normalized_return"] for r in rows] == [0.5, 0.5, 0.5]
    assert [r["value"] for r in rows] == [m.value for m in family.members]
    assert {r["seed"] for r in rows} == {2} and [r["member"] for r in rows] == [0, 1, 2]


def test_gridworld_paths_are_the_agents_cells_until_the_episode_ends():
    params = make_env("gridworld").params("train")
    cells = [(0, 0), (0, 1), (1, 1), (4, 4)]
    obs = jnp.stack(
        [gridworld.obs_from_positions(params, jnp.array(c), jnp.array([2, 2]), jnp.array([3, 0])) for c in cells]
    )
    mask = np.array([True, True, True, False])
    paths = paths_of("gridworld", np.asarray(obs)[None], mask[None])
    assert paths["agent"].tolist() == [[[0, 0], [0, 1], [1, 1], [-1, -1]]]
    assert paths["goals"].tolist() == [[[2, 2], [3, 0]]]


def test_the_judge_refuses_references_of_another_family(tmp_path, monkeypatch):
    cfg = load_config("params.yaml", ["scale=smoke"])
    spec = make_env("gridworld")
    members = {
        half: [
            {**m, "random_return": 0.5, "reference_return": 2.0}
            for m in describe(make_family(spec, dataclasses.replace(cfg.families.gridworld, val_seed=7), half))
        ]
        for half in ("val", "test")
    }
    folder = tmp_path / "results" / "family" / "gridworld"
    folder.mkdir(parents=True)
    (folder / "members.json").write_text(json.dumps(members))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileFormatError, match=r"members\.json: its val family .*run family@gridworld"):
        transfer_family.check_inputs("gridworld-bc", cfg)


def _rows(method, half, per_member_seeds):
    return [
        {"stage": "transfer_family", "env": "gridworld", "method": method, "family": half, "member": m, "seed": s,
         "normalized_return": v}
        for m, values in enumerate(per_member_seeds) for s, v in enumerate(values)
    ]  # fmt: skip


def test_the_family_claim_compares_medians_over_members_of_their_seed_means():
    judge = _family_claim("gridworld")
    # EvIL's seed means per member are 0.8 (median 0.8); its median over all (member, seed) values would be 0.6.
    evil = _rows("evil", "test", [[0.6, 1.0], [0.6, 1.0], [0.6, 1.0]])
    bc = _rows("bc", "test", [[0.7, 0.7]] * 3)
    airl = _rows("airl", "test", [[0.75, 0.75]] * 3)
    verdict, evidence = judge(Evidence([], None, evil + bc + airl + _rows("evil", "val", [[0.1]])))
    assert verdict == HOLDS and "evil 0.800" in evidence and "bc 0.700" in evidence and "n=3" in evidence
    verdict, _ = judge(Evidence([], None, evil + bc + _rows("airl", "test", [[0.9, 0.9]] * 3)))
    assert verdict == FAILS  # below AIRL
    verdict, evidence = judge(Evidence([], None, evil + bc))
    assert verdict == NOT_RUN and "airl" in evidence
