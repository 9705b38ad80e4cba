"""The transfer command: a saved reward trained on under any EnvParams override, with clear errors."""

import json
import re
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.envs import make_env
from evil.envs.reacher import fingertip_xy, goal_xy
from evil.io import FileFormatError, load_reward, save_reward
from evil.networks import quadratic_features
from evil.rewards import make_learned_reward

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def saved_reward(tmp_path_factory):
    spec = make_env("gridworld")
    reward = make_learned_reward(spec.obs_dim, spec.action_dim, spec.discrete, hidden=16, layers=1)
    stem = tmp_path_factory.mktemp("reward") / "reward"
    save_reward(stem, reward, reward.init(jax.random.PRNGKey(0)), env="gridworld")
    return stem


def cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "evil.transfer", *args], capture_output=True, text=True, cwd=REPO, timeout=600
    )


def test_reward_round_trip(saved_reward):
    reward, params, meta = load_reward(saved_reward)
    assert meta["env"] == "gridworld" and reward.obs_dim == 100 and not reward.state_action
    obs = make_env("gridworld").env.reset(jax.random.PRNGKey(1))[0]
    assert reward(params, obs, 0, obs).shape == ()


def test_linear_reward_starts_flat_and_round_trips(tmp_path):
    # layers=0 is a linear reward of the one-hot grid; init_scale=0 starts the search from R = 0.
    spec = make_env("gridworld")
    reward = make_learned_reward(spec.obs_dim, spec.action_dim, spec.discrete, layers=0, init_scale=0.0)
    params = reward.init(jax.random.PRNGKey(0))
    obs = jax.vmap(lambda k: spec.env.reset(k, spec.train_params)[0])(jax.random.split(jax.random.PRNGKey(2), 8))
    assert float(jnp.abs(reward.values(params, obs)).max()) == 0.0
    params = jax.tree.map(lambda x: x + 0.1 * jnp.arange(x.size).reshape(x.shape) / x.size, params)
    save_reward(tmp_path / "linear", reward, params, env="gridworld")
    loaded, loaded_params, _ = load_reward(tmp_path / "linear")
    assert loaded.net.hidden == () and len(jax.tree.leaves(loaded_params)) == 2  # one kernel, one bias
    np.testing.assert_allclose(loaded.values(loaded_params, obs), reward.values(params, obs), rtol=1e-6)
    assert float(jnp.std(reward.values(params, obs))) > 0


def test_quadratic_basis_can_say_near_the_goal_and_round_trips(tmp_path):
    # Reacher's state holds fingertip (through cos/sin) and goal: -|tip - goal|^2 is a quadratic form of it,
    # so a linear reward of the quadratic basis fits it exactly, and one of the raw state cannot.
    spec = make_env("reacher")
    obs = jax.vmap(lambda k: spec.env.reset(k, spec.train_params)[0])(jax.random.split(jax.random.PRNGKey(3), 256))
    target = -jnp.sum((fingertip_xy(obs) - goal_xy(obs)) ** 2, axis=-1)

    def residual(x):
        x = jnp.concatenate([x, jnp.ones((x.shape[0], 1))], axis=-1)
        w = jnp.linalg.lstsq(x, target)[0]
        return float(jnp.sqrt(jnp.mean((x @ w - target) ** 2)) / jnp.std(target))

    assert residual(quadratic_features(obs)) < 1e-3
    assert residual(obs) > 0.3
    reward = make_learned_reward(spec.obs_dim, spec.action_dim, spec.discrete, layers=0, basis="quadratic")
    params = reward.init(jax.random.PRNGKey(0))
    assert jax.tree.leaves(params)[-1].shape == (8 + 36, 1)  # kernel over 8 inputs and their 36 products
    save_reward(tmp_path / "quad", reward, params, env="reacher")
    loaded, loaded_params, meta = load_reward(tmp_path / "quad")
    assert meta["basis"] == "quadratic"
    np.testing.assert_allclose(loaded.values(loaded_params, obs), reward.values(params, obs), rtol=1e-6)
    meta["basis"] = "cubic"
    (tmp_path / "quad.json").write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match="quad.json.*basis 'cubic'"):
        load_reward(tmp_path / "quad")


def test_bad_reward_files_are_named(tmp_path, saved_reward):
    with pytest.raises(FileFormatError, match="nothing.json.*not found"):
        load_reward(tmp_path / "nothing")
    (tmp_path / "r.json").write_text('{"schema_version": 1}')
    with pytest.raises(FileFormatError, match="r.json.*missing keys"):
        load_reward(tmp_path / "r")


def test_transfer_command_on_a_new_wall_layout(saved_reward):
    out = cli(
        "--reward",
        str(saved_reward),
        "--env",
        "gridworld",
        "--updates",
        "2",
        "--seeds",
        "2",
        "--episodes",
        "16",
        "walls=...../...../#.###/...../.....",
    )
    assert out.returncode == 0, out.stderr
    assert "return:" in out.stdout and "over 2 PPO seeds" in out.stdout
    assert "normalised return vs oracle" in out.stdout


def test_transfer_command_on_the_true_reward_learns_a_new_layout():
    # `--reward true`: the judge's reference. On a walled layout no run has seen, fresh agents on the env's own
    # reward must reach the BFS oracle's return (a random policy gets about a third of it).
    out = cli(
        *("--reward", "true", "--env", "gridworld", "--updates", "100", "--seeds", "2", "--episodes", "64"),
        "walls=...../...../##.##/...../.....",
    )
    assert out.returncode == 0, out.stderr
    norm = float(out.stdout.split("normalised return vs oracle")[1].split(":")[1])
    assert norm > 0.9, out.stdout


def test_transfer_command_errors_speak_to_the_user(saved_reward, tmp_path):
    bad_key = cli("--reward", str(saved_reward), "--env", "gridworld", "--updates", "1", "wals=.....")
    assert bad_key.returncode == 2 and "no env parameter 'wals'" in bad_key.stderr
    wrong_env = cli("--reward", str(saved_reward), "--env", "cartpole", "--updates", "1")
    assert wrong_env.returncode == 2 and "learned on 'gridworld'" in wrong_env.stderr
    missing = cli("--reward", str(tmp_path / "absent"), "--env", "gridworld")
    assert missing.returncode == 2 and "absent.json" in missing.stderr and "Traceback" not in missing.stderr


def test_judging_other_rewards_and_layouts_reuses_one_program(saved_reward):
    """The judge's trainer and evaluator take reward and env params as arguments: a second reward on another
    wall layout runs the same compiled programs (no retrace), and the results follow the arguments."""
    from evil.envs.gridworld import layout_from_strings
    from evil.ppo import PPOConfig
    from evil.transfer import _agent_evaluator, _reward_trainer, evaluate_agents, train_on_reward

    spec = make_env("gridworld")
    reward, params, _ = load_reward(saved_reward)
    ppo = PPOConfig(num_envs=4, num_steps=8, num_minibatches=2, update_epochs=1, hidden=16)
    walled = spec.train_params.replace(walls=layout_from_strings([".....", ".....", "##.##", ".....", "....."]))
    other = jax.tree.map(lambda x: -x, params)
    results = []
    for p, env_params in ((params, spec.train_params), (other, walled)):
        agents, _ = train_on_reward(spec, env_params, reward, p, ppo, 3, jax.random.PRNGKey(0), 2)
        results.append(evaluate_agents(spec, env_params, ppo, agents, jax.random.PRNGKey(1), 16)[0])
    trainer = _reward_trainer(ppo, spec.env, reward, 3)
    evaluator = _agent_evaluator(ppo, spec.env, spec.action_dim, spec.discrete, 16, 30, False)
    assert trainer._cache_size() == 1 and evaluator._cache_size() == 1
    assert not np.allclose(results[0], results[1])  # the arguments, not a baked-in constant, decided the runs


def test_reward_files_that_do_not_fit_are_named(tmp_path, saved_reward):
    """A reward json with a bad field, without its env, or for another observation size: FileFormatError naming
    the file (and both shapes), never flax's ScopeParamShapeError later."""
    grid = make_env("gridworld")
    meta = json.loads(saved_reward.with_suffix(".json").read_text())
    stem = tmp_path / "r"
    (tmp_path / "r.msgpack").write_bytes(saved_reward.with_suffix(".msgpack").read_bytes())
    for change, pattern in (
        ({"hidden": "abc"}, "'hidden' should be a list of layer widths"),
        ({"activation": "swish"}, "'activation' should be one of"),
        ({"obs_dim": "100"}, "'obs_dim' should be an integer"),
        ({"scale": None}, "'scale' should be a finite number"),
    ):
        (tmp_path / "r.json").write_text(json.dumps({**meta, **change}))
        with pytest.raises(FileFormatError, match=f"r.json.*{pattern}"):
            load_reward(stem)
    (tmp_path / "r.json").write_text(json.dumps({k: v for k, v in meta.items() if k != "env"}))
    load_reward(stem)  # no env asked for: nothing to compare with
    with pytest.raises(FileFormatError, match="r.json.*no 'env' key.*'gridworld'"):
        load_reward(stem, spec=grid)
    with pytest.raises(FileFormatError, match="reward.json.*learned on 'gridworld', expected env 'cartpole'"):
        load_reward(saved_reward, env="cartpole")
    small = make_learned_reward(99, grid.action_dim, grid.discrete, hidden=16, layers=1)
    save_reward(stem, small, small.init(jax.random.PRNGKey(0)), env="gridworld")
    with pytest.raises(FileFormatError, match=r"r.json.*\(99, 4, True\), env 'gridworld' has \(100, 4, True\)"):
        load_reward(stem, spec=grid)


def test_the_judge_checks_a_saved_reward_against_its_env(tmp_path, saved_reward):
    from pipeline.judge import judge_saved_reward

    for suffix in (".json", ".msgpack"):
        (tmp_path / f"reward{suffix}").write_bytes(saved_reward.with_suffix(suffix).read_bytes())
    with pytest.raises(FileFormatError, match="reward.json.*learned on 'gridworld', expected env 'cartpole'"):
        judge_saved_reward(None, make_env("cartpole"), None, "train", tmp_path, None)  # fails before any work


def _main_exit(capsys, *args):
    from evil.transfer import main

    with pytest.raises(SystemExit) as exc:
        main(["--params", str(REPO / "params.yaml"), *args])
    return exc.value.code, capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (("--updates", "0"), "argument --updates: expected a positive integer"),
        (("--updates", "-1"), "argument --updates: expected a positive integer"),
        (("--seeds", "0"), "argument --seeds: expected a positive integer"),
        (("--episodes", "0"), "argument --episodes: expected a positive integer"),
        (("--episodes", "many"), "argument --episodes: expected a positive integer, got 'many'"),
        (("--env", "mountaincar"), "argument --env: invalid choice: 'mountaincar'"),
        (("max_steps_in_episode=0",), "max_steps_in_episode='0': an episode needs at least 1 step"),
        (("max_steps_in_episode=2.5",), "max_steps_in_episode='2.5': expected an integer"),
        (("walls=..../..../..../....",), "walls='..../..../..../....': a \\(4, 4\\) layout, expected \\(5, 5\\)"),
        (("wals=.....",), "no env parameter 'wals'"),
        (("walls",), "env override 'walls' is not key=value"),
    ],
)
def test_transfer_arguments_are_usage_errors(capsys, args, message):
    """Every bad argument stops before any work with exit 2 and a message naming the flag or override (before:
    tracebacks, `return: nan` with exit 0, `--updates 0` silently the default, override errors exit 1)."""
    env = () if "--env" in args else ("--env", "gridworld")
    code, err = _main_exit(capsys, "--reward", "true", *env, *args)
    assert code == 2, err
    assert re.search(message, err), err
    assert "Traceback" not in err


def test_transfer_override_values_must_fit_their_type():
    from evil.transfer import OverrideError, parse_env_overrides

    spec = make_env("reacher")
    assert float(parse_env_overrides(spec, spec.train_params, ["torque_scale=5.0"]).torque_scale) == 5.0
    for pair in ("torque_scale=.nan", "torque_scale=true", "torque_scale=[1, 2]", "torque_scale=["):
        with pytest.raises(OverrideError, match="torque_scale="):
            parse_env_overrides(spec, spec.train_params, [pair])
