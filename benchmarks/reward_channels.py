"""Which part of a recovered linear Gridworld reward costs its transfer: the saved reward judged as it is and with
the weights of some observation channels set to zero, by the pipeline's own judge and keys. A diagnostic: it
changes no saved reward and no pipeline output.

    python benchmarks/reward_channels.py --method evil --seeds 0 1 2                      # validation layout
    python benchmarks/reward_channels.py --method airl --seeds 0 1 2 --variants none wall
    python benchmarks/reward_channels.py --rewards DIR --seeds 11 12 --dynamics val train  # rewards saved elsewhere

A Gridworld observation is one-hot per cell and channel (`evil.envs.gridworld`: wall, agent, goal1, goal2), so a
linear reward (`reward.layers: 0`) is a sum of one weight per (cell, channel) plus a bias. A variant names the
channels whose weights are zeroed (`none`: the reward as saved; `wall`; `wall,agent`: only the goal channels and
the bias left). For each (seed, variant, dynamics) it prints one JSON line: the weights' mean |w| per channel and the
judge's normalised return and cross-entropy (`pipeline.judge.judge_reward`, key `judge_key(seed, dynamics)`,
the reward rescaled by the judge's one rule), the numbers stage `transfer` gives for the reward as saved. Run it in
the repository root after `dvc repro experts@gridworld online@gridworld-<method>` (it reads the experts' references
and demos there). Choose on `val`; `test` is there to be reported, not chosen on.
"""

from __future__ import annotations

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
import pipeline  # noqa: F401  (the stages' shared compilation cache, also before jax)

# isort: on

import argparse
import json
from pathlib import Path

import numpy as np

from evil.envs import make_env_from_config
from evil.envs.gridworld import AGENT, GOAL1, GOAL2, NUM_CHANNELS, WALL
from evil.io import load_reward
from evil.params import load_config
from pipeline.judge import judge_key, judge_reward

CHANNELS = {"wall": WALL, "agent": AGENT, "goal1": GOAL1, "goal2": GOAL2}  # name -> the env's channel index


def first_kernel(params) -> np.ndarray:
    mlp = params["params"]["MLP_0"]
    return np.asarray(mlp["Dense_0"]["kernel"])


def by_channel(kernel: np.ndarray) -> np.ndarray:
    """A view of the first layer's kernel as [cell, channel, unit] (the observation is cell-major)."""
    return kernel.reshape(-1, NUM_CHANNELS, kernel.shape[-1])


def zeroed(params, channels: list[str]):
    """The params with the first layer's weights of `channels` set to 0 (the reward then ignores them)."""
    kernel = first_kernel(params).copy()
    by_channel(kernel)[:, [CHANNELS[name] for name in channels]] = 0.0
    mlp = params["params"]["MLP_0"]
    return {**params, "params": {**params["params"], "MLP_0": {**mlp, "Dense_0": {**mlp["Dense_0"], "kernel": kernel}}}}


def channel_sizes(params) -> dict[str, float]:
    per = np.abs(by_channel(first_kernel(params))).mean(axis=(0, 2))
    return {name: round(float(per[index]), 4) for name, index in CHANNELS.items()}


def parse_variant(text: str) -> list[str]:
    names = [] if text == "none" else text.split(",")
    unknown = sorted(set(names) - set(CHANNELS))
    if unknown:
        raise SystemExit(f"unknown channel(s) {unknown} in variant {text!r}; channels: {', '.join(CHANNELS)}")
    return names


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--method", default="evil", help="whose saved rewards (data/online/gridworld-<method>)")
    ap.add_argument("--rewards", type=Path, help="the folder of seed<s>/reward.* (default: the method's)")
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--dynamics", nargs="+", default=["val"], choices=("train", "val", "test"))
    ap.add_argument("--variants", nargs="+", default=["none", "wall", "wall,agent"])
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    args = ap.parse_args()
    variants = {v: parse_variant(v) for v in args.variants}
    cfg = load_config(args.params)
    spec = make_env_from_config(cfg.envs, "gridworld")
    folder = args.rewards or Path("data/online") / f"gridworld-{args.method}"
    for seed in args.seeds:
        reward, params, _ = load_reward(folder / f"seed{seed}" / "reward", spec=spec)
        if reward.net.hidden or reward.state_action or reward.net.basis != "identity":
            raise SystemExit(f"{folder}/seed{seed}/reward is not linear in the state's one-hot grid: channels mix")
        for name, channels in variants.items():
            p = zeroed(params, channels)
            sizes = channel_sizes(p)
            for dyn in args.dynamics:
                judged = judge_reward(cfg, spec, spec.params(dyn), dyn, reward, p, judge_key(seed, dyn))
                row = {"seed": seed, "variant": name, "dynamics": dyn, "mean_abs_weight": sizes,
                       "normalized_return": round(judged["normalized_return"], 3),
                       "cross_entropy": round(judged["cross_entropy"], 3)}  # fmt: skip
                print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
