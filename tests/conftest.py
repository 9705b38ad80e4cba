import evil  # noqa: F401, I001  (sets the safe XLA flags before jax is imported)

import pytest


@pytest.fixture(scope="session")
def gridworld_oracle_demos():
    """`demos(spec, key, n)`: n trajectories of the BFS oracle on Gridworld `spec`'s train layout, one compiled
    rollout (shared by the BC and AIRL tests)."""
    import jax

    from evil import oracles
    from evil.demos import rollout

    def demos(spec, key, n):
        params = spec.train_params
        dist = jax.jit(oracles.bfs_distances)(params.walls)  # eager BFS dispatches op by op: ~10x slower

        def act(k, obs, state):
            return oracles.gridworld_oracle_action(state, params, k, dist)

        return jax.jit(lambda k: rollout(spec.env, params, act, k, n))(key)

    return demos
