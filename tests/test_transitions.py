"""evil.transitions: the known simulator's one-step error on demonstrated transitions (environment recovery)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil import recovery, transitions
from evil.demos import rollout
from evil.envs import make_env
from evil.oracles import oracle_act_fn

TRUTH = {"obstacle_r": 0.5, "obstacle_theta": 0.785398, "obstacle_radius": 0.25}


def _genome(obstacle: dict) -> dict:
    return {"reward": {}, "env": recovery.init_env_leaves(obstacle)}


def _data(spec, demos) -> dict:
    data = {k: jnp.asarray(getattr(demos, k)) for k in ("obs", "actions", "next_obs", "mask")}
    return {**data, "env_params": spec.train_params}


def _demos(spec, kind: str, episodes: int = 32):
    """The oracle (reaches the goal: re-draws) or uniform random actions (bump into the obstacle: slides)."""
    if kind == "oracle":
        act = oracle_act_fn(spec, spec.train_params)
    else:
        act = lambda key, obs, state: jax.random.uniform(key, (2,), minval=-1.0, maxval=1.0)
    return jax.jit(lambda k: rollout(spec.env, spec.train_params, act, k, episodes))(jax.random.PRNGKey(3))


@pytest.mark.parametrize("kind", ["oracle", "random"])
def test_pointmass_error_is_zero_at_the_truth_and_positive_elsewhere(kind):
    spec = make_env("pointmass", obstacle=True, fixed_goal=True, goal=(0.75, 0.75), **TRUTH)
    demos = _demos(spec, kind)
    data = _data(spec, demos)
    error = jax.jit(
        transitions.transition_error(transitions.pointmass_step_error, recovery.pointmass_genome_to_env_params)
    )
    moves = np.abs(np.asarray(demos.next_obs)[..., :2] - np.asarray(demos.obs)[..., :2]).max(-1)
    mask = np.asarray(demos.mask, bool)
    if kind == "oracle":  # the goal is reached and the agent re-drawn: those steps are no prediction
        assert np.sum(mask & (moves > 2 * float(spec.train_params.step_size))) >= 10
    assert float(error(_genome(TRUTH), data)) == 0.0
    wrongs = [{**TRUTH, "obstacle_radius": 0.35}, {**TRUTH, "obstacle_r": 0.3}]  # in the way of steps taken
    if kind == "random":  # it slides along the obstacle (the oracle's detour never touches it)
        wrongs.append({**TRUTH, "obstacle_radius": 1e-4})
    for wrong in wrongs:  # as if some step were missed by at least a hundredth of a step length
        assert float(error(_genome(wrong), data)) > 0.01**2 / mask.sum(), wrong


def test_pointmass_error_without_an_obstacle_is_zero_only_off_the_paths():
    """Demos of an open arena: an obstacle on the expert's way mispredicts its steps; one far in a corner the
    demos never visit predicts them all."""
    spec = make_env("pointmass", fixed_goal=True, goal=(0.75, 0.75))
    demos = _demos(spec, "oracle")
    data = _data(spec, demos)
    error = transitions.transition_error(transitions.pointmass_step_error, recovery.pointmass_genome_to_env_params)
    on_path = {"obstacle_r": 0.5, "obstacle_theta": 0.785398, "obstacle_radius": 0.2}
    corner = {"obstacle_r": 1.2, "obstacle_theta": -2.356, "obstacle_radius": 0.02}  # about (-0.85, -0.85)
    assert float(error(_genome(on_path), data)) > 0.01**2 / np.asarray(demos.mask).sum()
    positions = np.asarray(demos.obs)[np.asarray(demos.mask, bool)][:, :2]
    centre = 1.2 * np.array([np.cos(-2.356), np.sin(-2.356)])
    assert np.linalg.norm(positions - centre, axis=-1).min() > 0.02  # the corner obstacle touches no demo
    assert float(error(_genome(corner), data)) == pytest.approx(0.0, abs=1e-9)


def test_the_error_is_the_mean_over_unmasked_steps_and_the_fitness_adds_weight_times_it():
    spec = make_env("pointmass", obstacle=True, fixed_goal=True, goal=(0.75, 0.75), **TRUTH)
    data = _data(spec, _demos(spec, "random", episodes=4))
    error = transitions.transition_error(transitions.pointmass_step_error, recovery.pointmass_genome_to_env_params)
    wrong = _genome({**TRUTH, "obstacle_radius": 0.4})
    params = recovery.pointmass_genome_to_env_params(wrong, spec.train_params)
    flat = lambda x: np.asarray(x).reshape((-1,) + x.shape[2:])
    per_step = np.array(
        [transitions.pointmass_step_error(params, o, a, n) for o, a, n in
         zip(flat(data["obs"]), flat(data["actions"]), flat(data["next_obs"]), strict=True)]
    )  # fmt: skip
    keep = np.arange(per_step.size) % 3 != 0
    assert per_step[keep].max() > 0 and per_step[~keep].max() > 0  # both parts carry error
    masked = {**data, "mask": jnp.asarray(keep.reshape(data["mask"].shape))}
    scrambled = {**masked, "next_obs": masked["next_obs"] + 5.0 * (~masked["mask"])[..., None]}
    assert float(error(wrong, masked)) == pytest.approx(per_step[keep].mean(), rel=1e-5)
    assert float(error(wrong, scrambled)) == pytest.approx(per_step[keep].mean(), rel=1e-5)  # masked steps unread
    fitness = transitions.with_transition_error(lambda policy, agent, d, g: 2.0, error, 10.0)
    assert float(fitness(None, None, masked, wrong)) == pytest.approx(2.0 + 10.0 * per_step[keep].mean(), rel=1e-5)


def test_the_landscape_script_counts_re_draws_and_contacts_as_the_env_does():
    """benchmarks/transition_landscape.py: its re-draw count is the env's own reward count (1 per step onto the
    goal), and an open arena mispredicts some steps of demos that slide along the obstacle, the truth none."""
    from benchmark_script import load_benchmark

    landscape = load_benchmark("transition_landscape")
    spec = make_env("pointmass", obstacle=True, fixed_goal=True, goal=(0.75, 0.75), **TRUTH)
    for kind in ("oracle", "random"):
        demos = _demos(spec, kind)
        data = _data(spec, demos)
        mask = np.asarray(demos.mask, bool)
        assert landscape.reached(spec.train_params, data) == int(np.asarray(demos.rewards)[mask].sum())
        assert np.all(landscape.per_step(landscape.genome(*TRUTH.values()), data) == 0.0)
    open_arena = landscape.per_step(landscape.genome(0.5, 0.785398, 1e-4), data)  # the random demos
    assert open_arena.shape == (mask.sum(),) and (open_arena > 0).sum() >= 1
