"""AIRL (Fu, Luo & Levine 2018): adversarial IRL with a state-only reward that transfers across dynamics.

Discriminator `D(s,a,s') = exp f / (exp f + π(a|s))`, so `logit D = f(s,a,s') − log π(a|s)`, with

    f(s, a, s') = g(s') + γ (1 − terminal) h(s') − h(s)

`g` is the reward approximator — state-only, of the *next* observation as in `evil.rewards` (`g_network(cfg,
spec)` is a `LearnedReward` with `state_action=False`; `airl_reward_fn(cfg, spec)` is the reward_fn to hand a
fresh PPO for the transfer test). `h` is the shaping potential. Both are MLPs. `log π` comes from the current
generator and is a constant for the discriminator. Loss: binary cross-entropy, expert transitions labelled 1,
generator transitions 0, plus an R1 gradient penalty (Mescheder et al. 2018) on expert inputs:
`gp_weight · E_expert ||∇_(s,s') f||²` — the gradient of the part of the logit that has parameters (log π has
none), w.r.t. both observations — and `g_l1 · ‖g‖₁` (both 0 in Fu et al.'s form; named options).

Terminals. The discriminator knows which transitions end an episode (demonstrations and generator rollouts
both carry a mask; a step whose successor is masked out before the horizon is a true termination), so its f
masks `γh(s')` there: the absorbing state has potential 0 and the terminal value has to live in `g`, which is
what the transfer uses. PPO's `reward_fn(params, obs, action, next_obs)` gets no terminal flag, so the generator
cannot be given that masked f. Two generator rewards (`generator_reward`):

* `"g"` (a named variant): `g(s') − ent_weight · log π(a|s)`. Along an episode that terminates, the masked f sums to
  the g return minus `h(s_0)` (the shaping telescopes and vanishes at the terminal; at the time limit PPO
  bootstraps the tail), so this is policy-equivalent to AIRL's `log D − log(1 − D) = f − log π`, only without
  shaping's variance reduction — and the generator is trained on the very reward that is transferred;
* `"f"` (default, Fu et al.'s own `log D − log(1 − D)`): `g(s') + γh(s') − h(s) − ent_weight · log π(a|s)`,
  unmasked; the discriminator is then trained with the
  same unmasked f so both agree, and `γh(s_T)` acts as a learned terminal bonus that is *not* part of `g`.

Both are multiplied by `reward_scale` (see AIRLConfig). `log π` in the generator reward is the policy snapshot at
the start of the iteration (PPO's own entropy bonus, `ppo_cfg.ent_coef`, acts on top of it).

Each iteration (one `lax.scan` step; the whole fit is one compiled call):
1. the current generator rolls out `episodes_per_iter` fresh episodes with `evil.demos.rollout` (the first
   episode of each environment, `horizon` steps simulated per environment) — PPO's own rollouts are not
   returned by `make_train`, so the discriminator gets a separate, on-policy batch;
2. `disc_steps` Adam steps on minibatches of `disc_batch_size` expert and as many generator transitions;
3. `ppo_updates_per_iter` PPO updates on the generator reward, warm-started from the current agent
   (`init=agent`; PPO's optimiser and environments restart each iteration).

Environment steps consumed: `env_steps_budget(cfg, ppo_cfg, horizon)`, which `metrics["env_steps"]` reproduces
from what was actually simulated.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from evil.demos import Demonstrations, policy_act_fn, rollout
from evil.fitness import l1_norm
from evil.networks import ACTIVATIONS, RewardMLP
from evil.ppo import Agent, PPOConfig, init_agent, make_policy, make_train
from evil.rewards import LearnedReward, make_learned_reward
from evil.schema import at_least, one_of, positive, validate

GENERATOR_REWARDS = ("g", "f")


@dataclass(frozen=True)
class AIRLConfig:
    """AIRL hyperparameters. Defaults: the CPU setting that lifts a 5x5 Gridworld generator from random (0.62)
    to 1.29-1.49 (5 seeds; the expert gets 2.0) in 180k env steps with PPOConfig(num_envs=16, num_steps=32,
    lr=3e-3). An iteration costs ~0.1 s compiled on 2 busy cores; compilation (15-30 s) dominates such a run."""

    iterations: int = at_least(60, 1)  # adversarial iterations (rollout -> discriminator -> PPO)
    episodes_per_iter: int = at_least(32, 1)  # generator episodes rolled out per iteration for the discriminator
    ppo_updates_per_iter: int = at_least(4, 0)  # PPO updates per iteration (each ppo_cfg.steps_per_update env steps)
    # The discriminator has to keep up with a moving generator: 10 steps at 1e-3 left f nearly constant (g only
    # drifted to the log π level), 50 steps at 3e-3 separate expert and generator at ~75-80 % accuracy.
    disc_steps: int = at_least(50, 0)  # discriminator Adam steps per iteration
    disc_batch_size: int = at_least(128, 1)  # expert transitions per discriminator step (and as many generator ones)
    disc_lr: float = positive(3e-3)  # discriminator Adam step size
    disc_weight_decay: float = 0.0  # AdamW decay on g and h (0 = plain Adam)
    # L1 on g's parameters (weights and biases, as EvIL's distillation penalises its reward) added to the
    # discriminator loss: the analogue of EvIL's L1, so that weights the data does not hold decay (0 = none).
    g_l1: float = at_least(0.0, 0.0)
    # R1 weight on expert inputs (0 disables: Fu et al. use none; 0.1 is the named "gp" option)
    gp_weight: float = at_least(0.0, 0.0)
    hidden: int = at_least(64, 1)  # width of the g and h MLPs
    layers: int = at_least(2, 0)  # depth of the g and h MLPs (0: linear)
    activation: str = one_of("tanh", ACTIVATIONS)
    gamma: float | None = None  # discount inside f; None = ppo_cfg.gamma (they should agree)
    ent_weight: float = at_least(1.0, 0.0)  # weight of −log π in the generator reward (1: log D − log(1−D))
    # "f" (default): Fu et al.'s log D - log(1 - D) = f - log π; "g": the named variant g - log π (module docstring)
    generator_reward: str = one_of("f", GENERATOR_REWARDS)
    # PPO clips each value update to ±clip_eps around the old prediction, so returns of large magnitude (AIRL's
    # per-step reward sits near log π_E, several units below 0) are fitted slowly. A positive factor keeps the
    # optimal policy; a fresh PPO on 0.2·g reached 1.11-1.54 in 100 updates, on g 0.58-0.99 (3 seeds). The
    # warm-started generator itself barely cares (its critic tracks the reward): 1.38 vs 1.32 (5-seed means).
    reward_scale: float = positive(0.2)  # positive factor on the generator reward (a sign flip would invert the task)

    def __post_init__(self):
        validate(AIRLConfig, self, "AIRLConfig")


def env_steps_budget(cfg: AIRLConfig, ppo_cfg: PPOConfig, horizon: int) -> int:
    """Environment steps one `fit` simulates: rollouts for the discriminator plus PPO's own."""
    per_iter = cfg.episodes_per_iter * horizon + cfg.ppo_updates_per_iter * ppo_cfg.steps_per_update
    return cfg.iterations * per_iter


def g_network(cfg: AIRLConfig, spec) -> LearnedReward:
    """The reward approximator `g` as a `LearnedReward` (state-only, of `next_obs`): init, apply, reward maps."""
    return make_learned_reward(
        spec.obs_dim, spec.action_dim, spec.discrete, cfg.hidden, cfg.layers, cfg.activation, state_action=False
    )


def airl_reward_fn(cfg: AIRLConfig, spec):
    """The transferable reward for `make_train`: `reward_fn(g_params, obs, action, next_obs) = scale · g(next_obs)`.

    `reward_scale` is the one the generator was trained with (it only helps PPO's value fit, see AIRLConfig); the
    −log π term is left out: a fresh PPO regularises with its own `ent_coef`.
    """
    g_net = g_network(cfg, spec)

    def reward_fn(g_params, obs, action, next_obs):
        return cfg.reward_scale * g_net(g_params, obs, action, next_obs)

    return reward_fn


def terminal_flags(mask: jax.Array) -> jax.Array:
    """`[N, T]` bool: step t ended its episode by termination (valid, successor invalid, before the last step).

    An episode still alive at the last stored step is taken as truncated (a termination exactly there is
    indistinguishable from the time limit in the stored mask).
    """
    mask = jnp.asarray(mask, bool)
    nxt = jnp.concatenate([mask[:, 1:], jnp.ones_like(mask[:, :1])], axis=1)
    return mask & ~nxt


def _flat_transitions(d: Demonstrations) -> dict:
    n = d.mask.size
    out = dict(obs=d.obs, action=d.actions, next_obs=d.next_obs, terminal=terminal_flags(d.mask), mask=d.mask)
    return {k: jnp.asarray(v).reshape((n,) + jnp.shape(v)[2:]) for k, v in out.items()}


def make_airl(cfg: AIRLConfig, ppo_cfg: PPOConfig, spec, horizon: int | None = None):
    """Build `fit(key, demos, env_params, init=None) -> (g_params, agent, metrics)`; jit it (one compiled call).

    `horizon` (static) is the rollout length per generator episode, default `spec.train_params.max_steps_in_episode`
    (env params are traced inside `fit`, so it cannot be read from them). `init` optionally warm-starts the
    generator (e.g. from BC). metrics, one entry per iteration: `policy_return` (mean true return of the
    iteration's generator rollouts, i.e. the policy *before* that iteration's PPO updates), `ppo_return` (mean
    true return of episodes finished inside PPO), `disc_loss`, `gp`, `g_l1` (‖g‖₁, when on), `expert_acc` /
    `policy_acc` (share classified correctly), `g_expert` / `g_policy` (mean g(s') on each batch), `env_steps`
    (cumulative). `final_return` is one more rollout of the returned agent (evaluation; not counted in `env_steps`).
    """
    env = spec.env
    gamma = ppo_cfg.gamma if cfg.gamma is None else cfg.gamma
    horizon = int(spec.train_params.max_steps_in_episode if horizon is None else horizon)
    mask_terminal = cfg.generator_reward == "g"
    policy = make_policy(ppo_cfg, spec.action_dim, spec.discrete)
    g_net = g_network(cfg, spec)
    h_net = RewardMLP((cfg.hidden,) * cfg.layers, cfg.activation)
    if cfg.disc_weight_decay:
        disc_tx = optax.adamw(cfg.disc_lr, weight_decay=cfg.disc_weight_decay)
    else:
        disc_tx = optax.adam(cfg.disc_lr)

    def shaped(disc, obs, action, next_obs, terminal):
        # f = g(s') + γ(1 − terminal)h(s') − h(s) for one transition.
        keep = 1.0 - terminal.astype(jnp.float32) if mask_terminal else 1.0
        g = g_net(disc["g"], obs, action, next_obs)
        return g + gamma * keep * h_net.apply(disc["h"], next_obs) - h_net.apply(disc["h"], obs)

    def generator_reward(params, obs, action, next_obs):
        disc = params["disc"]
        r = g_net(disc["g"], obs, action, next_obs)
        if cfg.generator_reward == "f":
            r = r + gamma * h_net.apply(disc["h"], next_obs) - h_net.apply(disc["h"], obs)
        if cfg.ent_weight:
            r = r - cfg.ent_weight * policy(params["agent"], obs).log_prob(action)
        return cfg.reward_scale * r

    ppo_train = make_train(ppo_cfg, env, generator_reward, max_updates=max(cfg.ppo_updates_per_iter, 1))

    def logits(disc, agent, batch):
        f = jax.vmap(shaped, in_axes=(None, 0, 0, 0, 0))(
            disc, batch["obs"], batch["action"], batch["next_obs"], batch["terminal"]
        )
        logp = jax.vmap(lambda o, a: policy(agent, o).log_prob(a))(batch["obs"], batch["action"])
        return f, f - jax.lax.stop_gradient(logp)

    def disc_loss(disc, agent, expert, gen):
        _, le = logits(disc, agent, expert)
        f_gen, lg = logits(disc, agent, gen)
        bce = -(jax.nn.log_sigmoid(le).mean() + jax.nn.log_sigmoid(-lg).mean()) / 2

        def f_of_obs(o, o2, a, t):
            return shaped(disc, o, a, o2, t)

        grads = jax.vmap(jax.grad(f_of_obs, argnums=(0, 1)))(
            expert["obs"], expert["next_obs"], expert["action"], expert["terminal"]
        )
        gp = jnp.mean(sum(jnp.sum(gr**2, axis=-1) for gr in grads))
        aux = dict(
            disc_loss=bce,
            gp=gp,
            expert_acc=jnp.mean(le > 0),
            policy_acc=jnp.mean(lg < 0),
        )
        loss = bce + cfg.gp_weight * gp
        if cfg.g_l1:  # traced only when on, so Fu et al.'s form compiles to the same program as before
            aux["g_l1"] = l1_norm(disc["g"])
            loss = loss + cfg.g_l1 * aux["g_l1"]
        return loss, aux

    def sample(key, flat):
        w = flat["mask"].astype(jnp.float32)
        idx = jax.random.choice(key, w.shape[0], (cfg.disc_batch_size,), p=w / jnp.maximum(w.sum(), 1.0))
        return {k: v[idx] for k, v in flat.items()}

    def g_mean(disc, flat):
        g = jax.vmap(g_net, in_axes=(None, 0, 0, 0))(disc["g"], flat["obs"], flat["action"], flat["next_obs"])
        w = flat["mask"].astype(jnp.float32)
        return (g * w).sum() / jnp.maximum(w.sum(), 1.0)

    def fit(key, demos: Demonstrations, env_params, init: Agent | None = None):
        expert = _flat_transitions(demos)
        k_agent, k_g, k_h, k_iters, k_final = jax.random.split(key, 5)
        agent = init_agent(ppo_cfg, k_agent, spec.obs_dim, spec.action_dim, spec.discrete) if init is None else init
        disc = {"g": g_net.init(k_g), "h": h_net.init(k_h, jnp.zeros((spec.obs_dim,)))}

        def collect(key, agent):
            return rollout(env, env_params, policy_act_fn(policy, agent), key, cfg.episodes_per_iter, horizon)

        def iteration(carry, key):
            agent, disc, opt_state, steps = carry
            k_roll, k_disc, k_ppo = jax.random.split(key, 3)
            traj = collect(k_roll, agent)
            gen = _flat_transitions(traj)
            steps = steps + traj.mask.size

            def disc_step(carry, key):
                disc, opt_state = carry
                k_e, k_g = jax.random.split(key)
                grads, aux = jax.grad(disc_loss, has_aux=True)(disc, agent, sample(k_e, expert), sample(k_g, gen))
                updates, opt_state = disc_tx.update(grads, opt_state, disc)
                return (optax.apply_updates(disc, updates), opt_state), aux

            (disc, opt_state), aux = jax.lax.scan(
                disc_step, (disc, opt_state), jax.random.split(k_disc, cfg.disc_steps)
            )
            state, ppo_m = ppo_train(k_ppo, {"disc": disc, "agent": agent}, env_params, cfg.ppo_updates_per_iter, agent)
            steps = steps + ppo_m["env_steps"].max()  # PPO's own count of the steps it simulated
            row = {k: v.mean() for k, v in aux.items()}
            row.update(
                policy_return=(traj.rewards * traj.mask).sum(1).mean(),
                ppo_return=jnp.nanmean(ppo_m["true_return"]),
                g_expert=g_mean(disc, expert),
                g_policy=g_mean(disc, gen),
                env_steps=steps,
            )
            return (state.agent, disc, opt_state, steps), row

        carry = (agent, disc, disc_tx.init(disc), jnp.asarray(0, jnp.int32))
        (agent, disc, _, _), metrics = jax.lax.scan(iteration, carry, jax.random.split(k_iters, cfg.iterations))
        final = collect(k_final, agent)
        metrics["final_return"] = (final.rewards * final.mask).sum(1).mean()
        return disc["g"], agent, metrics

    return fit
