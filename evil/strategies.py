"""ES strategies by name (evosax), for the EvIL outer loop: `make_strategy(name, population, solution, sigma, lr)`
-> (strategy, its params). The names are `evil.config.STRATEGIES`."""

from __future__ import annotations

import jax.numpy as jnp
import optax
from evosax.algorithms import CMA_ES, SNES, Open_ES, Sep_CMA_ES, xNES

from evil.config import STRATEGIES


def make_strategy(name: str, population: int, solution, sigma: float, lr: float):
    """evosax strategy by name and its params: std starts (Open-ES: stays) at `sigma`; Adam(lr) where it takes one."""
    if name == "open_es":
        es = Open_ES(
            population,
            solution=solution,
            use_antithetic_sampling=True,
            optimizer=optax.adam(lr),
            std_schedule=optax.constant_schedule(sigma),
        )
        return es, es.default_params
    if name in ("snes", "xnes"):
        es = (SNES if name == "snes" else xNES)(population, solution=solution, optimizer=optax.adam(lr))
    elif name in ("cma_es", "sep_cma_es"):
        # CMA-ES moves its mean by recombination (no optimiser); `lr` does not apply.
        es = (CMA_ES if name == "cma_es" else Sep_CMA_ES)(population, solution=solution)
    else:
        raise ValueError(f"unknown ES strategy {name!r}; valid names: {list(STRATEGIES)}")
    return es, es.default_params.replace(std_init=jnp.asarray(sigma, jnp.float32))
