"""Stage `offline@<variant>`: EvIL with no access to the environment, from ONE expert trajectory (issue 15).

Every variant reads experts@pointmass's single-trajectory set `<offline.demos>_demos_n1` and learns a reward with
EvIL's one ES loop (`evil.es`, `evil.runner`) inside a learned environment (`evil.envs.learned`):
  2a  the model's weights evolved with the reward (genome leaf "dynamics", `evil.offline.evolved_model_hooks`);
      the reward known in structure, an MLP of the agent-goal distance (`offline.reward`);
  2b  as 2a with the full reward MLP (`offline.evil.reward`);
  2c  as 2b, plus `offline.mse_weight` x the evolved model's one-step error on the demo transitions in the fitness;
  2d  the model (`offline.model`, a VAE by default) fit by supervised learning on the trajectory, then frozen;
  2e  as 2d, fit on `offline.weak_fraction` of the transitions (a deliberately weaker model);
  2f  the online reference: EvIL in the true Pointmass of the set, from the same trajectory;
  bc  behavioural cloning on the same trajectory (`offline.bc`; with one trajectory there is none to validate on,
      so early stopping watches the trajectory's own loss).
The judge, the same for every variant: the offline product is a policy, so fresh PPO agents (`transfer.pointmass`:
its PPO, budget, agents and reward rule) train on the final reward INSIDE the final learned environment (2f: the true
one) and are run in the TRUE dynamics of the set: normalised return against the set's expert (1) and a random
policy (0), and cross-entropy on the set's held-out expert rollouts. BC's policy is judged directly. Also measured:
the reward's own transfer (fresh agents trained on it in the true dynamics, what the reward is worth once the
environment is available) and the model's one-step MSE on the held-out rollouts. Summary rows: stage "offline",
env "pointmass", method "evil" (variant 2a-2f) or "bc", dynamics "train" (where the demos come from), env_steps in
the TRUE environment (0 offline). Writes results/offline/<variant>/{metrics.json, curves.csv, summary_rows.json};
each seed is kept as it finishes (`pipeline.resumable`), so a killed stage resumes with the seeds it lacks.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from evil import offline
from evil.config import Config
from evil.contract import OFFLINE_VARIANTS
from evil.demos import load_demos
from evil.envs import make_env_from_config
from evil.envs.learned import fit_model, learned_spec, make_model, one_step_mse
from evil.evaluate import normalized_return
from evil.fitness import select_fitness
from evil.io import FileFormatError, load_json, save_csv, save_json, save_npz
from evil.params import ConfigError
from evil.recovery import pointmass_set_params
from evil.transfer import Rescaled, evaluate_agents, judge_factor, train_on_reward
from pipeline.common import DATA, RESULTS, Staging, run_main, summary_row, write_stage_summary
from pipeline.judge import judge_key, judge_ppo
from pipeline.resumable import TaskStore, map_resumable

TARGETS = (*OFFLINE_VARIANTS, "bc")


def demo_set(cfg: Config):
    """(true spec with the set's dynamics as its train params, the one trajectory, the held-out rollouts)."""
    name = cfg.offline.demos
    spec = make_env_from_config(cfg.envs, "pointmass")
    truth = spec.train_params if name == "train" else pointmass_set_params(spec.train_params, cfg.envs.pointmass, name)
    spec = dataclasses.replace(spec, train_params=truth)
    stem = DATA / "experts" / "pointmass"
    demos = load_demos(stem / f"{name}_demos_n1", spec=spec, dynamics=name, kind="demos", env_params=truth)
    if demos.num_trajectories != 1:
        raise FileFormatError(f"{stem / (name + '_demos_n1')}.npz: holds {demos.num_trajectories} trajectories, not 1")
    heldout = load_demos(stem / f"{name}_heldout", spec=spec, dynamics=name, kind="heldout", env_params=truth)
    return spec, demos, heldout


def reference(cfg: Config) -> tuple[float, float]:
    """(expert return, random return) of the set's dynamics, from experts@pointmass."""
    name = cfg.offline.demos
    path = RESULTS / "experts" / "pointmass" / ("metrics.json" if name == "train" else "recovery_sets.json")
    try:
        m = load_json(path)[name]
        ref = float(m["expert_return"]), float(m["random_return"])
    except (KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(f"{path}: no {name} expert_return / random_return ({exc!r})") from exc
    if not np.all(np.isfinite(ref)):
        raise FileFormatError(f"{path}: the {name} expert / random returns {ref} are not finite")
    return ref


@dataclasses.dataclass(frozen=True)
class OfflineData:
    """What a variant learns from and is judged against: the true spec (its train params: the set's dynamics), the
    one trajectory, the held-out rollouts, and the set's (expert, random) returns."""

    spec: object
    demos: object
    heldout: object
    reference: tuple[float, float]


def offline_data(cfg: Config) -> OfflineData:
    """The stage's data, from experts@pointmass (`offline.demos`)."""
    spec, demos, heldout = demo_set(cfg)
    return OfflineData(spec, demos, heldout, reference(cfg))


def check_config(variant: str, cfg: Config) -> None:
    ocfg = cfg.offline
    if variant in offline.EVOLVED and ocfg.evolved.kind != "mlp":
        raise ConfigError(
            f"offline.evolved.kind={ocfg.evolved.kind!r}: an evolved model must be the mlp kind (ES evolves the "
            "decoder alone; a VAE's latent has no encoder to give it meaning)"
        )
    if variant == "2a" and ocfg.evil.restarts.count > 1:
        raise ConfigError(
            "offline@2a's goal-distance reward cannot be negated for restarts: offline.evil.restarts.count=1"
        )


def _judge(cfg: Config, data: OfflineData, train_spec, train_params, reward, reward_params, key) -> dict:
    """Fresh PPO agents on the (rescaled) reward in `train_spec`/`train_params`, run in the TRUE dynamics."""
    tcfg, ppo_cfg = cfg.transfer.pointmass, judge_ppo(cfg, "pointmass")
    k_train, k_eval = jax.random.split(key)
    spec, demos, heldout = data.spec, data.demos, data.heldout
    factor = judge_factor(reward, reward_params, demos) if tcfg.reward_rule == "true_mean_abs" else 1.0
    scaled = (reward_params, jnp.asarray(factor, jnp.float32))
    agents, _ = train_on_reward(
        train_spec, train_params, Rescaled(reward), scaled, ppo_cfg, tcfg.num_updates, k_train, tcfg.seeds
    )
    returns, ces = evaluate_agents(spec, spec.train_params, ppo_cfg, agents, k_eval, cfg.evaluation.episodes, heldout)
    expert_r, random_r = data.reference
    return {
        "return": float(returns.mean()),
        "normalized_return": normalized_return(float(returns.mean()), random_r, expert_r),
        "cross_entropy": float(np.mean(ces)),
        "judge_reward_factor": factor,
    }


def _bc_seed(cfg: Config, seed: int, data: OfflineData) -> dict:
    from evil.baselines import make_bc

    spec, demos, heldout = data.spec, data.demos, data.heldout
    ppo_cfg = judge_ppo(cfg, "pointmass")
    start = time.time()
    # One trajectory: nothing to hold out, so BC's early stopping watches the trajectory's own loss.
    agent, m = jax.block_until_ready(
        jax.jit(make_bc(cfg.offline.bc, ppo_cfg, spec))(jax.random.PRNGKey(seed), demos, demos)
    )
    wall = time.time() - start
    batch = jax.tree.map(lambda x: x[None], agent)
    returns, ces = evaluate_agents(
        spec, spec.train_params, ppo_cfg, batch, judge_key(seed, "train"), cfg.evaluation.episodes, heldout
    )
    expert_r, random_r = data.reference
    n = int(m["epochs_run"])
    return {
        "seed": seed,
        "policy": {
            "return": float(returns[0]),
            "normalized_return": normalized_return(float(returns[0]), random_r, expert_r),
            "cross_entropy": float(ces[0]),
        },
        "wall_s": wall,
        "true_env_steps": 0,
        "curves": {
            "seed": np.full(n, seed),
            "step": np.arange(1, n + 1),  # the epoch
            "train_loss": np.asarray(m["train_loss"])[:n],
        },
    }


def _environment(variant: str, cfg: Config, spec, demos, seed: int):
    """(the spec EvIL trains in, its env params, the model or None, its decoder or None, make_evil options)."""
    ocfg, key = cfg.offline, jax.random.PRNGKey(seed)
    if variant == offline.ONLINE:
        return spec, spec.train_params, None, None, {}
    if variant in offline.FITTED:
        fraction = ocfg.weak_fraction if variant == "2e" else 1.0
        model = make_model(dataclasses.replace(ocfg.model, fraction=fraction), spec)
        decoder = fit_model(model, demos, key)[0]["decoder"]
        inside = learned_spec(spec, model, decoder, demos)
        return inside, inside.train_params, model, decoder, {}
    model = make_model(ocfg.evolved, spec)
    decoder0 = model.init(key)["decoder"]
    inside = learned_spec(spec, model, decoder0, demos)
    init_genome, to_env_params = offline.evolved_model_hooks(model, decoder0)
    return inside, inside.train_params, model, decoder0, {"init_genome": init_genome, "to_env_params": to_env_params}


ROLLOUTS = 4  # held-out expert trajectories whose actions each model replays from their real start


def believed_paths(model, decoder, heldout, seed: int) -> np.ndarray:
    """The model's open-loop prediction of the first `ROLLOUTS` held-out expert trajectories (their real starts and
    actions) -> float32[ROLLOUTS, T + 1, obs_dim], beside `heldout.obs` for the dashboard (NaN after an episode)."""
    n = min(ROLLOUTS, heldout.num_trajectories)
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    obs, act = jnp.asarray(heldout.obs[:n]), jnp.asarray(heldout.actions[:n])
    paths = np.asarray(jax.vmap(lambda o, a, k: offline.open_loop(model, decoder, o[0], a, k))(obs, act, keys))
    mask = np.concatenate([np.ones((n, 1), bool), np.asarray(heldout.mask[:n], bool)], axis=1)
    return np.where(mask[..., None], paths, np.nan).astype(np.float32)


def run_seed(variant: str, cfg: Config, seed: int, data: OfflineData | None = None) -> dict:
    """One seed of a variant on `data` (default: the stage's, `offline_data(cfg)`)."""
    from evil.es import make_evil
    from evil.runner import train_evil

    data = data or offline_data(cfg)
    if variant == "bc":
        return _bc_seed(cfg, seed, data)
    ocfg = cfg.offline
    spec, demos, heldout = data.spec, data.demos, data.heldout
    start = time.time()
    inside, params, model, decoder, hooks = _environment(variant, cfg, spec, demos, seed)
    ecfg = ocfg.evil if variant != "2a" else dataclasses.replace(ocfg.evil, reward=ocfg.reward)
    reward = ecfg.reward.build(inside)
    options = {}
    if hooks:
        options.update(init_genome=hooks["init_genome"](reward), genome_to_env_params=hooks["to_env_params"])
    if variant == "2c":
        base = select_fitness(ecfg.fitness, ecfg.l1_lambda, spec.discrete)
        options["fitness_fn"] = offline.model_mse_fitness(base, model, ocfg.mse_weight, offline.step_scale(demos))
    evil = make_evil(ecfg, inside, demos, params, **options)
    model_curve: list[float] = []  # the evolved model's one-step error on the trajectory, after every chunk

    def on_chunk(done, rows, state):
        if hooks:
            dynamics = evil.mean_genome(state)["dynamics"]
            model_curve.extend([float(one_step_mse(model, dynamics, demos, jax.random.PRNGKey(0)))] * len(rows["k"]))

    state, hist = train_evil(
        ecfg, inside, demos, jax.random.PRNGKey(seed), ecfg.generations, on_chunk=on_chunk, evil=evil
    )
    wall = time.time() - start
    genome = evil.mean_genome(state)
    final_params = evil.genome_to_env_params(genome, params) if hooks else params
    final_decoder = genome["dynamics"] if hooks else decoder
    judge = functools.partial(_judge, cfg, data)
    policy = judge(inside, final_params, evil.reward, genome["reward"], judge_key(seed, "train"))
    reward_only = judge(spec, spec.train_params, evil.reward, genome["reward"], judge_key(seed, "val"))
    model_mse = None if model is None else one_step_mse(model, final_decoder, heldout, jax.random.PRNGKey(seed))
    beliefs = None if model is None else believed_paths(model, final_decoder, heldout, seed)
    n = len(hist["k"])
    nan = np.full(n, np.nan)
    curves = {
        "seed": np.full(n, seed),
        "step": np.arange(1, n + 1),  # the generation (BC's curves: the epoch)
        "k": np.asarray(hist["k"]),
        "fitness_mean": np.asarray(hist["fitness_mean"]),
        "mean_fitness": np.asarray(hist.get("mean_fitness", nan)),
        "model_demo_mse": np.asarray(model_curve) if hooks else nan,
    }
    return {
        "seed": seed,
        "policy": policy,
        "reward_in_true_env": reward_only,
        "model_heldout_mse": model_mse,
        "beliefs": beliefs,
        "wall_s": wall,
        "learned_env_steps": int(hist["env_steps"][-1]) if variant != offline.ONLINE else 0,
        "true_env_steps": int(hist["env_steps"][-1]) if variant == offline.ONLINE else 0,
        "final_mean_fitness": float(curves["mean_fitness"][-1]),
        "curves": curves,
    }


def write_results(variant: str, cfg: Config, results: list[dict], root) -> None:
    out = root / RESULTS / "offline" / variant
    method = "bc" if variant == "bc" else "evil"
    rows, metrics = [], {"variant": variant, "demos": f"{cfg.offline.demos}_demos_n1", "expert_random": reference(cfg)}
    for r in results:
        judged = r["policy"]
        rows.append(
            summary_row(
                stage="offline",
                env="pointmass",
                method=method,
                variant="" if variant == "bc" else variant,
                seed=r["seed"],
                dynamics="train",
                normalized_return=judged["normalized_return"],
                cross_entropy=judged["cross_entropy"],
                env_steps=r["true_env_steps"],
                wall_s=r["wall_s"],
                model_heldout_mse=r.get("model_heldout_mse"),
                **{"return": judged["return"]},
            )
        )
        metrics[f"seed{r['seed']}"] = {k: v for k, v in r.items() if k not in ("curves", "seed", "beliefs")}
    norm = np.array([r["policy"]["normalized_return"] for r in results], float)
    metrics["normalized_return"] = {
        "mean": float(norm.mean()),
        "se": float(norm.std(ddof=1) / np.sqrt(len(norm))) if len(norm) > 1 else float("nan"),
    }
    # What each seed's final model believes, beside what happened (2f and bc have no model: no believed paths).
    _, _, heldout = demo_set(cfg)
    n = min(ROLLOUTS, heldout.num_trajectories)
    real = np.concatenate([np.asarray(heldout.obs[:n]), np.asarray(heldout.next_obs[:n, -1:])], axis=1)
    mask = np.concatenate([np.ones((n, 1), bool), np.asarray(heldout.mask[:n], bool)], axis=1)
    believed = [r["beliefs"] for r in results if r.get("beliefs") is not None]
    save_npz(
        out / "rollouts.npz",
        seeds=np.array([r["seed"] for r in results if r.get("beliefs") is not None], np.int32),
        believed=np.stack(believed) if believed else np.zeros((0, *real.shape), np.float32),
        real=np.where(mask[..., None], real, np.nan).astype(np.float32),
    )
    save_csv(out / "curves.csv", {k: np.concatenate([r["curves"][k] for r in results]) for k in results[0]["curves"]})
    save_json(out / "metrics.json", metrics)
    write_stage_summary(out / "summary_rows.json", rows)


def run(variant: str, cfg: Config) -> None:
    check_config(variant, cfg)
    demo_set(cfg)
    reference(cfg)
    staging = Staging(f"offline/{variant}")
    # What a seed reads: the set's one trajectory, its held-out rollouts and its references (experts@pointmass).
    store = TaskStore.open(
        "offline", variant, cfg, inputs=[DATA / "experts" / "pointmass", RESULTS / "experts" / "pointmass"]
    )
    results = map_resumable(functools.partial(run_seed, variant, cfg), cfg.seeds, store)
    write_results(variant, cfg, results, staging.root)
    staging.commit()
    store.clear()


def main(argv=None):
    run_main(run, "offline", TARGETS, argv)


if __name__ == "__main__":
    main()
