"""The paper's Remark through the trainer: one iteration of `algo: ppo2` from `make_train` gives the parameters of an
independently written PPO2 update (OpenAI baselines' formulas) from the same segment, keys and minibatch order.

The reference below uses none of the package's loss, target or optimiser code: only the network's forward
functions (the parameters under test) and the collected segment. Two choices follow this package's documented
reading rather than baselines' code (docs/ppn.md, "Choices where the paper is silent"): advantages are standardised
over the whole batch, not per minibatch, and Adam adds its epsilon to the bias-corrected second moment (PyTorch's
and optax's placement; the paper's implementation is PyTorch).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.flatten_util import ravel_pytree

from ppn_jax import Config, hyperparams, make_train, rollout

CONFIG = Config(task="toy_balance", algo="ppo2", num_envs=8, unroll_length=48, num_minibatches=4, num_epochs=3,
                episode_length=15, iterations_per_chunk=1, total_steps=8 * 48 * 4)


def huber(e):
    a = jnp.abs(e)
    return jnp.where(a <= 1.0, 0.5 * e * e, a - 0.5)


def squared(e):
    return 0.5 * e * e


def gaussian_log_prob(a, mean, log_std):
    return jnp.sum(-0.5 * ((a - mean) / jnp.exp(log_std)) ** 2 - log_std - 0.5 * np.log(2 * np.pi), axis=-1)


def gae_numpy(rewards, values, next_values, terminated, truncated, gamma, lam):
    """Baselines' backward recursion, [T, E]; a truncated step bootstraps from its true next observation."""
    advantages = np.zeros_like(rewards)
    after = np.zeros(rewards.shape[1])
    for t in reversed(range(rewards.shape[0])):
        alive = 1.0 - terminated[t]
        delta = rewards[t] + gamma * alive * next_values[t] - values[t]
        after = delta + gamma * lam * alive * (1.0 - truncated[t]) * after
        advantages[t] = after
    return advantages


def ppo2_update(net, state, traj, config, value_loss, learning_rate=None, log_std=None, policy_clip=True):
    """One PPO2 iteration's parameters from the trajectory: GAE, clipped surrogate, clipped value loss, global-norm
    clip, Adam (default: the first iteration's learning rate and std), K epochs of M shuffled minibatches.
    policy_clip False drops the ratio's clip (to show that a test depends on it)."""
    p0 = state.params["net"]
    stats = state.obs_stats

    def normalize(x):
        return jnp.clip((x - stats.mean) / jnp.sqrt(stats.var + 1e-8), -10.0, 10.0)

    T, E = traj.logp.shape
    obs = normalize(traj.obs).reshape(T * E, -1)
    values = np.asarray(net.value(p0, net.encode(p0, normalize(traj.obs))))
    next_values = np.asarray(net.value(p0, net.encode(p0, normalize(traj.step.next_obs))))
    ret_std = np.sqrt(np.asarray(state.return_stats.var) + 1e-8)
    rewards = np.clip(np.asarray(traj.step.reward) / ret_std, -10.0, 10.0)
    terminated = np.asarray(traj.step.terminated, np.float64)
    truncated = np.asarray(traj.step.truncated, np.float64)
    adv = gae_numpy(rewards, values, next_values, terminated, truncated, config.gamma, config.gae_lambda)
    returns = (adv + values).reshape(-1)
    adv = adv.reshape(-1)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    old_values, old_logp = values.reshape(-1), np.asarray(traj.logp).reshape(-1)
    adv, returns, old_values, old_logp = (jnp.asarray(x, jnp.float32) for x in (adv, returns, old_values, old_logp))
    actions = traj.action.reshape(T * E, -1)
    log_std = jnp.full(actions.shape[-1:], np.log(config.sigma_start) if log_std is None else log_std)
    learning_rate = config.learning_rate if learning_rate is None else learning_rate
    eps, h = config.clip_eps, {"huber": huber, "squared": squared}[value_loss]
    ratio_eps = eps if policy_clip else 1e9

    def loss(p, idx):
        s = net.encode(p, obs[idx])
        ratio = jnp.exp(gaussian_log_prob(actions[idx], net.policy_mean(p, s), log_std) - old_logp[idx])
        a = adv[idx]
        pg_loss = jnp.mean(jnp.maximum(-a * ratio, -a * jnp.clip(ratio, 1 - ratio_eps, 1 + ratio_eps)))
        v = net.value(p, s)
        v_clipped = old_values[idx] + jnp.clip(v - old_values[idx], -eps, eps)
        vf_loss = jnp.mean(jnp.maximum(h(v - returns[idx]), h(v_clipped - returns[idx])))
        return pg_loss + config.alpha_v * vf_loss

    grad = jax.jit(jax.grad(loss))
    params = p0
    # Adam's moments carry over from the earlier iterations (zero before the first): optax's chain holds them second,
    # flat over every parameter.
    adam, unravel = state.opt_state[1], ravel_pytree(state.params)[1]
    m, v2, step = unravel(adam.mu)["net"], unravel(adam.nu)["net"], int(adam.count)
    b1, b2 = 0.9, 0.999
    _, update_key = jax.random.split(state.key)
    size = T * E // config.num_minibatches
    for epoch_key in jax.random.split(update_key, config.num_epochs):
        order = np.asarray(jax.random.permutation(epoch_key, T * E))
        for j in range(config.num_minibatches):
            g = grad(params, order[j * size:(j + 1) * size])
            norm = jnp.sqrt(sum(jnp.sum(x * x) for x in jax.tree.leaves(g)))  # tf.clip_by_global_norm's rule
            g = jax.tree.map(lambda x: x * config.max_grad_norm / jnp.maximum(norm, config.max_grad_norm), g)  # noqa: B023
            step += 1
            m = jax.tree.map(lambda m_, g_: b1 * m_ + (1 - b1) * g_, m, g)
            v2 = jax.tree.map(lambda v_, g_: b2 * v_ + (1 - b2) * g_ * g_, v2, g)
            params = jax.tree.map(
                lambda p, m_, v_: p - learning_rate * (m_ / (1 - b1**step))  # noqa: B023
                / (jnp.sqrt(v_ / (1 - b2**step)) + 1e-5),  # noqa: B023
                params, m, v2)
    return params


def collect_segment(trainer, state, config, log_std=None):
    """The segment the trainer's iteration collects: same policy, statistics, std (default: the first iteration's)
    and key."""
    log_std = jnp.full((trainer.action_size,), np.log(config.sigma_start) if log_std is None else log_std)
    return rollout.collect(
        trainer.env, trainer.network, state.params, state.obs_stats, log_std, state.rollout,
        unroll_length=config.unroll_length, episode_length=config.episode_length, gamma=config.gamma,
        obs_clip=config.obs_clip, reset_states=config.reset_states,
    )


@pytest.mark.parametrize("value_loss", ["huber", "squared"])
@pytest.mark.parametrize("program", ["alone", "shared_d2"])
def test_ppo2_iteration_through_the_trainer_equals_an_independent_ppo2_update(program, value_loss):
    config = CONFIG.replace(regression_loss=value_loss)
    shared = (config.replace(algo="ppn", depth=2),) if program == "shared_d2" else ()
    trainer = make_train(config, shared)
    state = trainer.init(jax.random.PRNGKey(7), hyperparams(config))
    new_state, metrics = jax.jit(trainer.iteration)(state)
    if shared:
        assert metrics.loss.policy.shape == (3,)  # the program is sized for d=2, with a reward head
    carry, traj = collect_segment(trainer, state, config)
    # the same rollout compiled into another program: equal up to float rounding
    np.testing.assert_allclose(np.asarray(carry.discounted_return), np.asarray(new_state.rollout.discounted_return),
                               rtol=1e-6)
    assert bool(np.any(traj.step.terminated)) and bool(np.any(traj.step.truncated))  # both kinds of episode end

    want = ppo2_update(trainer.network, state, traj, config, value_loss)
    got = new_state.params["net"]
    moved = 0.0
    for (path, a), b, b0 in zip(jax.tree_util.tree_flatten_with_path(got)[0], jax.tree.leaves(want),
                                jax.tree.leaves(state.params["net"]), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6,
                                   err_msg=jax.tree_util.keystr(path))
        moved = max(moved, float(np.max(np.abs(np.asarray(b) - np.asarray(b0)))))
    assert moved > 1e-4  # the update did move the parameters (a few lr-sized Adam steps)


def test_ppo2_iteration_with_clipped_ratios_and_live_normalisers_equals_the_independent_update():
    """A later iteration at a large learning rate: the observation and return statistics are no identities, the
    learning rate and std have moved along their schedules, and many ratios leave the clip range, so the
    comparison fails if the trainer dropped the policy clip or either normaliser."""
    config = CONFIG.replace(learning_rate=3e-2, num_epochs=4, total_steps=8 * 48 * 6, regression_loss="squared")
    trainer = make_train(config)
    step = jax.jit(trainer.iteration)
    state = trainer.init(jax.random.PRNGKey(3), hyperparams(config))
    for _ in range(2):
        state, _ = step(state)
    new_state, metrics = step(state)
    assert float(np.max(np.abs(np.asarray(state.obs_stats.mean)))) > 0.05
    assert float(np.max(np.abs(np.asarray(state.obs_stats.var) - 1.0))) > 0.05
    assert abs(float(np.sqrt(state.return_stats.var)) - 1.0) > 0.1  # rewards are rescaled
    assert float(metrics.loss.policy_clip_frac[0]) > 0.05  # the clip is in play

    progress = float(state.env_steps) / config.total_steps
    log_std = (1 - progress) * np.log(config.sigma_start) + progress * np.log(config.sigma_end)
    learning_rate = config.learning_rate * (1.0 - float(state.iteration) / config.num_iterations)
    _, traj = collect_segment(trainer, state, config, log_std)
    got = jax.tree.leaves(new_state.params["net"])
    want = jax.tree.leaves(ppo2_update(trainer.network, state, traj, config, "squared", learning_rate, log_std))
    for a, b in zip(got, want, strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-3, atol=1e-4)  # large steps: rounding grows
    unclipped = jax.tree.leaves(ppo2_update(trainer.network, state, traj, config, "squared", learning_rate, log_std,
                                            policy_clip=False))
    assert max(float(np.max(np.abs(a - b))) for a, b in zip(got, unclipped, strict=True)) > 1e-2
