"""Demonstrations: layout, round trip, and every kind of bad file refused with a message naming it."""

import json

import jax
import numpy as np
import pytest

from evil.demos import Demonstrations, load_demos, policy_act_fn, rollout, save_demos
from evil.envs import make_env
from evil.evaluate import random_act_fn
from evil.io import FileFormatError, load_params, save_params
from evil.oracles import gridworld_oracle_action


@pytest.fixture(scope="module")
def grid_demos():
    spec = make_env("gridworld")
    p = spec.train_params

    def oracle(key, obs, state):
        return gridworld_oracle_action(state, p, key)

    return spec, jax.jit(lambda k: rollout(spec.env, p, oracle, k, 12))(jax.random.PRNGKey(0))


def test_rollout_layout_counts_first_episode_only(grid_demos):
    spec, d = grid_demos
    assert d.obs.shape == (12, 30, spec.obs_dim) and d.actions.shape == (12, 30) and d.mask.shape == (12, 30)
    assert d.actions.dtype == np.int32
    # The oracle always finishes: return 2 in every trajectory, and padding follows the end.
    np.testing.assert_allclose(d.returns, 2.0)
    lengths = np.asarray(d.lengths)
    assert np.all(lengths < 30)
    for n, length in enumerate(lengths):
        assert np.asarray(d.mask[n, :length]).all() and not np.asarray(d.mask[n, length:]).any()
        assert np.asarray(d.rewards[n, length:]).sum() == 0


def test_continuous_rollout_keeps_sampled_action():
    spec = make_env("reacher")
    d = jax.jit(lambda k: rollout(spec.env, spec.train_params, random_act_fn(spec.env, spec.train_params), k, 3))(
        jax.random.PRNGKey(0)
    )
    assert d.actions.shape == (3, 200, 2) and d.actions.dtype == np.float32 and np.asarray(d.mask).all()


def test_round_trip(tmp_path, grid_demos):
    _, d = grid_demos
    save_demos(tmp_path / "demos", d, env="gridworld", dynamics="train", env_params={}, seed=3, expert_return=2.0)
    back = load_demos(tmp_path / "demos", env="gridworld")
    for k, v in d.arrays().items():
        np.testing.assert_array_equal(np.asarray(v), back.arrays()[k])
    assert back.meta["seed"] == 3 and back.meta["schema_version"] == 1
    assert back.subset(1).num_trajectories == 1


def _saved(tmp_path, d):
    save_demos(tmp_path / "demos", d, env="gridworld", dynamics="train", env_params={}, seed=0, expert_return=2.0)
    return tmp_path / "demos.npz", tmp_path / "demos.json"


def _rewrite_npz(path, **changes):
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    arrays.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        del arrays[k]
    np.savez(path, **arrays)


def test_missing_files_are_named(tmp_path, grid_demos):
    npz, js = _saved(tmp_path, grid_demos[1])
    npz.unlink()
    with pytest.raises(FileFormatError, match=f"{npz}.*not found"):
        load_demos(tmp_path / "demos")
    with pytest.raises(FileFormatError, match="elsewhere.json.*not found"):
        load_demos(tmp_path / "elsewhere")


def test_truncated_npz_is_named(tmp_path, grid_demos):
    npz, _ = _saved(tmp_path, grid_demos[1])
    npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    with pytest.raises(FileFormatError, match=f"{npz}.*truncated or corrupt"):
        load_demos(tmp_path / "demos")


def test_wrong_shape_is_named(tmp_path, grid_demos):
    npz, _ = _saved(tmp_path, grid_demos[1])
    _rewrite_npz(npz, obs=np.zeros((12, 29, 100), np.float32))
    with pytest.raises(FileFormatError, match=f"{npz}.*'obs' has shape"):
        load_demos(tmp_path / "demos")


def test_nan_is_named(tmp_path, grid_demos):
    npz, _ = _saved(tmp_path, grid_demos[1])
    with np.load(npz) as f:
        obs = f["obs"].copy()
    obs[3, 4, 5] = np.nan
    _rewrite_npz(npz, obs=obs)
    with pytest.raises(FileFormatError, match=f"{npz}.*'obs' contains NaN"):
        load_demos(tmp_path / "demos")


def test_wrong_dtype_and_missing_array_are_named(tmp_path, grid_demos):
    npz, _ = _saved(tmp_path, grid_demos[1])
    _rewrite_npz(npz, mask=np.ones((12, 30), np.float32))
    with pytest.raises(FileFormatError, match=f"{npz}.*'mask' has dtype"):
        load_demos(tmp_path / "demos")
    _rewrite_npz(npz, mask=None)
    with pytest.raises(FileFormatError, match=f"{npz}.*missing arrays.*mask"):
        load_demos(tmp_path / "demos")


def test_wrong_schema_version_and_env_are_named(tmp_path, grid_demos):
    _, js = _saved(tmp_path, grid_demos[1])
    meta = json.loads(js.read_text())
    js.write_text(json.dumps({**meta, "schema_version": 99}))
    with pytest.raises(FileFormatError, match=f"{js}.*schema_version 99"):
        load_demos(tmp_path / "demos")
    js.write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match=f"{js}.*'gridworld', expected 'reacher'"):
        load_demos(tmp_path / "demos", env="reacher")
    js.write_text("{not json")
    with pytest.raises(FileFormatError, match=f"{js}.*not valid JSON"):
        load_demos(tmp_path / "demos")
    js.write_text(json.dumps({k: v for k, v in meta.items() if k != "horizon"}))
    with pytest.raises(FileFormatError, match=f"{js}.*missing keys.*horizon"):
        load_demos(tmp_path / "demos")


def test_params_round_trip_and_bad_params_file(tmp_path):
    from evil.ppo import PPOConfig, init_agent

    agent = init_agent(PPOConfig(hidden=8), jax.random.PRNGKey(0), 4, 2, True)
    path = save_params(tmp_path / "agent.msgpack", agent)
    back = load_params(path, agent)
    assert all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(agent), jax.tree.leaves(back), strict=True))
    other = init_agent(PPOConfig(hidden=16), jax.random.PRNGKey(0), 4, 2, True)
    with pytest.raises(FileFormatError, match=f"{path}.*shape"):
        load_params(path, other)
    path.write_bytes(b"\x00garbage")
    with pytest.raises(FileFormatError, match=f"{path}.*cannot restore"):
        load_params(path, agent)


def test_demonstrations_are_a_pytree(grid_demos):
    _, d = grid_demos
    assert isinstance(jax.tree.map(lambda x: x[:2], d), Demonstrations)


def test_policy_act_fn_samples_stochastically():
    from evil.ppo import PPOConfig, init_agent, make_policy

    cfg = PPOConfig(hidden=8)
    agent = init_agent(cfg, jax.random.PRNGKey(0), 4, 3, True)
    act = policy_act_fn(make_policy(cfg, 3, True), agent)
    draws = jax.vmap(lambda k: act(k, np.zeros(4, np.float32), None))(jax.random.split(jax.random.PRNGKey(1), 300))
    assert len(np.unique(np.asarray(draws))) == 3


# --- what the caller expects: the env's sizes and actions, the dynamics and their env params (issue 18) --------


def _edit_meta(js, **changes):
    meta = json.loads(js.read_text())
    js.write_text(json.dumps({**meta, **changes}))


def test_out_of_range_actions_are_named(tmp_path, grid_demos):
    spec, d = grid_demos
    npz, _ = _saved(tmp_path, d)
    with np.load(npz) as f:
        actions = f["actions"].copy()
    actions[2, 1] = 7  # Gridworld has 4 actions
    _rewrite_npz(npz, actions=actions)
    with pytest.raises(FileFormatError, match=f"{npz}.*holds action 7.*'gridworld' has actions 0..3"):
        load_demos(tmp_path / "demos", spec=spec)
    actions[2, 1] = -1  # refused even when the caller gives no spec
    _rewrite_npz(npz, actions=actions)
    with pytest.raises(FileFormatError, match=f"{npz}.*holds -1"):
        load_demos(tmp_path / "demos")


def test_continuous_actions_for_a_discrete_env_are_named(tmp_path, grid_demos):
    spec, d = grid_demos
    npz, js = _saved(tmp_path, d)
    _rewrite_npz(npz, actions=np.zeros((12, 30, 2), np.float32))
    _edit_meta(js, discrete=False, action_dim=2)  # a self-consistent file, for the wrong env
    with pytest.raises(FileFormatError, match=f"{npz}.*continuous, but env 'gridworld' has 4 discrete actions"):
        load_demos(tmp_path / "demos", spec=spec)
    continuous = make_env("reacher")
    _edit_meta(js, env="reacher", obs_dim=8)
    obs = np.zeros((12, 30, 8), np.float32)
    _rewrite_npz(npz, actions=np.zeros((12, 30), np.int32), obs=obs, next_obs=obs)
    with pytest.raises(FileFormatError, match=f"{npz}.*the metadata says False"):
        load_demos(tmp_path / "demos")
    _edit_meta(js, discrete=True, action_dim=0)
    with pytest.raises(FileFormatError, match=f"{npz}.*continuous actions of size 2"):
        load_demos(tmp_path / "demos", spec=continuous)


def test_obs_size_that_does_not_match_the_env_is_named(tmp_path, grid_demos):
    spec, d = grid_demos
    npz, js = _saved(tmp_path, d)
    _rewrite_npz(npz, obs=np.zeros((12, 30, 99), np.float32), next_obs=np.zeros((12, 30, 99), np.float32))
    with pytest.raises(FileFormatError, match=f"{npz}.*obs_dim 99, the metadata says 100"):
        load_demos(tmp_path / "demos")
    _edit_meta(js, obs_dim=99)
    with pytest.raises(FileFormatError, match=f"{npz}.*size 99, env 'gridworld' observes 100"):
        load_demos(tmp_path / "demos", spec=spec)


def _saved_as(tmp_path, d, spec, dynamics, kind="demos"):
    from evil.demos import env_params_to_dict

    save_demos(
        tmp_path / "demos",
        d,
        env=spec.name,
        dynamics=dynamics,
        kind=kind,
        env_params=env_params_to_dict(spec.params(dynamics)),
        seed=0,
        expert_return=2.0,
    )
    return tmp_path / "demos.json"


def test_demos_of_other_dynamics_are_refused(tmp_path, grid_demos):
    spec, d = grid_demos
    js = _saved_as(tmp_path, d, spec, "train")
    back = load_demos(tmp_path / "demos", spec=spec, dynamics="train", kind="demos")  # the valid file loads
    np.testing.assert_array_equal(back.actions, np.asarray(d.actions))
    _edit_meta(js, dynamics="test")  # the train file's json saying "test"
    with pytest.raises(FileFormatError, match=f"{js}.*dynamics 'test', expected 'train'"):
        load_demos(tmp_path / "demos", spec=spec, dynamics="train")
    _saved_as(tmp_path, d, spec, "test")  # the test demos copied over the train ones, relabelled by hand
    _edit_meta(js, dynamics="train")
    with pytest.raises(FileFormatError, match=f"{js}.*env param 'walls'.*the train dynamics"):
        load_demos(tmp_path / "demos", spec=spec, dynamics="train")
    _saved_as(tmp_path, d, spec, "train")
    _edit_meta(js, env_params={"walls": []})
    with pytest.raises(FileFormatError, match=f"{js}.*env_params has keys \\['walls'\\]"):
        load_demos(tmp_path / "demos", spec=spec, dynamics="train")


def test_heldout_demos_in_place_of_demos_are_refused(tmp_path, grid_demos):
    spec, d = grid_demos
    js = _saved_as(tmp_path, d, spec, "train", kind="heldout")
    with pytest.raises(FileFormatError, match=f"{js}.*kind 'heldout', expected 'demos'"):
        load_demos(tmp_path / "demos", spec=spec, dynamics="train", kind="demos")


def test_metadata_of_the_wrong_type_is_named(tmp_path, grid_demos):
    _, js = _saved(tmp_path, grid_demos[1])
    for key, value, what in (
        ("num_trajectories", "12", "integer >= 1"),
        ("horizon", 0, "integer >= 1"),
        ("env_params", [1], "object"),
        ("discrete", 1, "true or false"),
        ("schema_version", True, "not supported"),
    ):
        meta = json.loads(js.read_text())
        _edit_meta(js, **{key: value})
        with pytest.raises(FileFormatError, match=f"{js}.*{what}"):
            load_demos(tmp_path / "demos")
        js.write_text(json.dumps(meta))
    js.write_text("[1, 2]")
    with pytest.raises(FileFormatError, match=f"{js}.*expected a JSON object"):
        load_demos(tmp_path / "demos")


def test_mask_that_restarts_after_the_end_is_named(tmp_path, grid_demos):
    npz, _ = _saved(tmp_path, grid_demos[1])
    with np.load(npz) as f:
        mask = f["mask"].copy()
    mask[0, -1] = True  # every oracle episode ends before step 30
    _rewrite_npz(npz, mask=mask)
    with pytest.raises(FileFormatError, match=f"{npz}.*'mask' turns True again"):
        load_demos(tmp_path / "demos")
