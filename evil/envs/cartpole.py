"""gymnax ``CartPole-v1`` with gravity as the transfer knob (train 9.8, test 2x by default).

CartPole's EnvParams carry derived fields (``total_mass = masscart + masspole``,
``polemass_length = masspole * length``) that the dynamics read directly; change physics through
``with_physics`` so they stay consistent.
"""

import gymnax
from gymnax.environments.classic_control.cartpole import EnvParams

TRAIN_GRAVITY = 9.8
TEST_GRAVITY = 2 * TRAIN_GRAVITY
VAL_GRAVITY = 1.5 * TRAIN_GRAVITY  # the validation dynamics: heavier, but not the test case


def with_physics(
    params: EnvParams,
    *,
    gravity: float | None = None,
    masscart: float | None = None,
    masspole: float | None = None,
    length: float | None = None,
    force_mag: float | None = None,
) -> EnvParams:
    """Copy of CartPole ``params`` with the given fields replaced and the derived fields recomputed."""
    changes = {
        k: v
        for k, v in dict(
            gravity=gravity, masscart=masscart, masspole=masspole, length=length, force_mag=force_mag
        ).items()
        if v is not None
    }
    params = params.replace(**changes)
    return params.replace(total_mass=params.masscart + params.masspole, polemass_length=params.masspole * params.length)


def with_gravity(params: EnvParams, gravity: float) -> EnvParams:
    return with_physics(params, gravity=gravity)


def make_cartpole(train_gravity: float = TRAIN_GRAVITY, test_gravity: float = TEST_GRAVITY):
    """``(env, train_params, test_params)``, the standard 500-step CartPole-v1 with the given gravities."""
    env, params = gymnax.make("CartPole-v1")
    return env, with_gravity(params, train_gravity), with_gravity(params, test_gravity)
