"""gymnax environments whose physics live in EnvParams (so they can be vmapped, transferred and evolved)."""

from evil.envs.registry import DYNAMICS, ENV_NAMES, EnvSpec, make_env, make_env_from_config

__all__ = ["DYNAMICS", "ENV_NAMES", "EnvSpec", "make_env", "make_env_from_config"]
