"""The training state and `make_train(config)`: one iteration = rollout, advantages, windows, K epochs of updates.

Everything here is pure and jit-able. `make_train(config)` returns a `Trainer` whose functions take and return a
`TrainState`; `jax.jit(jax.vmap(trainer.train))(keys)` trains many independent agents in one program, and the
command uses `train_chunk` to hand metrics to the host between compiled chunks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from ppn_jax import distribution, envs, losses, normalize, rollout, targets, tasks
from ppn_jax.config import Config, ConfigError
from ppn_jax.networks import Network, make_network, observe
from ppn_jax.process import prepare_process
from ppn_jax.program import HyperParams, check_shareable, hyperparams, program_shape
from ppn_jax.validation import validate


@struct.dataclass
class TrainState:
    """Everything one agent's training carries from iteration to iteration."""

    params: Any  # {"net": network parameters, "log_std": [A] when std_mode is 'learned'}
    opt_state: Any
    obs_stats: normalize.RunningStats  # [O]
    return_stats: normalize.RunningStats  # []
    rollout: rollout.RolloutCarry  # env states [E], discounted returns [E], the rollout's key
    key: jax.Array  # for shuffling minibatches
    iteration: jax.Array  # int32, iterations done
    env_steps: jax.Array  # int32, env steps taken by this agent
    hparams: HyperParams


@struct.dataclass
class IterationMetrics:
    """What one iteration reports; loss metrics are means over all epochs and minibatches."""

    loss: losses.LossMetrics
    grad_norm: jax.Array
    explained_variance: jax.Array
    learning_rate: jax.Array
    policy_std: jax.Array  # mean over action dimensions
    episode_return: jax.Array  # mean raw return of the episodes that finished in this iteration (0 if none)
    episode_length: jax.Array
    episodes: jax.Array  # how many finished
    return_in_progress: jax.Array  # mean raw return so far of the episodes still running at the iteration's end
    env_steps: jax.Array  # after this iteration
    finite: jax.Array  # bool: the loss and every parameter are finite


class Trainer(NamedTuple):
    config: Config
    env: Any
    obs_size: int
    action_size: int
    network: Network
    init: Callable  # (key, hparams=None) -> TrainState
    iteration: Callable  # TrainState -> (TrainState, IterationMetrics)
    train_chunk: Callable  # TrainState -> (TrainState, IterationMetrics [iterations_per_chunk])
    train: Callable  # (key, hparams=None) -> (TrainState, IterationMetrics [num_iterations])


def current_log_std(state: TrainState, xp=jnp) -> tuple[jax.Array, jax.Array]:
    """(the schedule's log-std at the agent's env steps, the log-std the policy acts with now [A] or []); of a
    stacked state, with a leading agent axis. xp=numpy reads it on the host without compiling anything."""
    hp = state.hparams
    scheduled = distribution.scheduled_log_std(state.env_steps, hp.total_steps, hp.sigma_start, hp.sigma_end, xp)
    if "log_std" not in state.params:
        return scheduled, scheduled
    # A program that mixes learned and scheduled stds gives every agent a log-std parameter; the flag picks.
    learned = xp.expand_dims(xp.asarray(hp.learned_std), -1)
    return scheduled, xp.where(learned, state.params["log_std"], xp.expand_dims(scheduled, -1))


def all_finite(tree) -> jax.Array:
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)]))


def standardize(x: jax.Array, over: jax.Array | None = None) -> jax.Array:
    """(x - mean) / (std + 1e-8), with the mean and std of `over` (default: x itself)."""
    over = x if over is None else over
    return (x - jnp.mean(over)) / (jnp.std(over) + 1e-8)


def explained_variance(prediction: jax.Array, target: jax.Array) -> jax.Array:
    return 1.0 - jnp.var(target - prediction) / jnp.maximum(jnp.var(target), 1e-8)


def check_network(network: Network, shape) -> None:
    """ConfigError where a network of the user's own lacks what the program's agents use."""
    if not isinstance(network, Network):
        raise ConfigError(f"network must be a ppn_jax.networks.Network (network_from_module builds one), not a "
                          f"{type(network).__name__}.")
    if (shape.num_states > 1 or shape.use_reward) and (network.transition is None or network.reward is None):
        raise ConfigError("this program's PPN agents roll the abstract state forward: the network needs a "
                          "transition and a reward head (network_from_module(model, has_model=True)).")


class Optimised(NamedTuple):
    """What the update's minibatch steps carry: one agent's parameters and optimiser state."""

    params: Any
    opt_state: Any


def make_optimizer(max_grad_norm, learning_rate) -> optax.GradientTransformation:
    """Baselines' optimiser as an optax chain: global-norm clip, Adam (epsilon 1e-5), learning rate. Both numbers may
    be traced (each agent's own, the rate annealed per iteration); the state's structure does not depend on them.
    It runs on one flat vector of every parameter (`optax.flatten`), so that the clip's norm and Adam's moments are a
    few kernels on a GPU rather than a few per parameter array; Adam's moments are kept flat, [P]."""
    return optax.flatten(optax.chain(
        optax.clip_by_global_norm(max_grad_norm),
        optax.scale_by_adam(eps=1e-5),
        optax.scale_by_learning_rate(learning_rate),
    ))


def make_train(config: Config, shared_with: tuple[Config, ...] = (), env: Any = None,
               network: Network | None = None) -> Trainer:
    """The pure training functions of `config`. `shared_with`: other runs whose agents this program also trains
    (their own `hyperparams` passed to `init`); they may differ from `config` only in traced, variant and host
    fields, and the update is sized for the largest depth among them all. `env`: an environment object with brax's
    `Env` interface to train on instead of the task `config.task` names (which is then only the run's label).
    `network`: a `Network` of your own (`networks.network_from_module`) in place of the one `config.network`
    names; its parameters start from its own `init`, so `network_init` does not apply to it."""
    prepare_process()
    own_env = env is not None
    for one in (config, *shared_with):
        validate(one, own_env=own_env)
    check_shareable((config, *shared_with))
    shape = program_shape((config, *shared_with))
    if own_env:
        envs.check_env(env)
    else:
        env = tasks.make_env(config.task)
    obs_size, action_size = envs.observation_size(env), env.action_size
    initial_nets = {init: make_network(config.network, action_size, config.hidden_size, config.project_states,
                                       config.network_dtype, init) for init in shape.network_inits}
    if network is not None:
        check_network(network, shape)
        initial_nets = {init: network for init in shape.network_inits}
    net = next(iter(initial_nets.values()))  # the inits share one architecture, so any one applies them all
    optimizer = make_optimizer(config.max_grad_norm, config.learning_rate)  # its state's structure, for init
    num_states, use_reward = shape.num_states, shape.use_reward
    regression = shape.regression_losses[0] if len(shape.regression_losses) == 1 else "either"
    settings = losses.LossSettings(num_states, use_reward, regression, config.unroll_depth)
    learned_std, scheduled_std = "learned" in shape.std_modes, "schedule" in shape.std_modes
    batch_advantages, minibatch_advantages = "batch" in shape.advantage_scopes, "minibatch" in shape.advantage_scopes
    T, E, M = config.unroll_length, config.num_envs, config.num_minibatches

    def init(key, hp: HyperParams | None = None) -> TrainState:
        hp = hyperparams(config) if hp is None else hp
        net_key, env_key, rollout_key, key = jax.random.split(key, 4)
        inputs = (jnp.zeros((obs_size,)), jnp.zeros((action_size,)))
        params = {"net": initial_nets[shape.network_inits[0]].init(net_key, *inputs)}
        if len(initial_nets) > 1:
            orthogonal = initial_nets["orthogonal"].init(net_key, *inputs)
            params["net"] = jax.tree.map(lambda o, lecun: jnp.where(hp.orthogonal_init, o, lecun), orthogonal,
                                         params["net"])
        if learned_std:
            params["log_std"] = jnp.full((action_size,), hp.init_log_std)
        return TrainState(
            params=params,
            opt_state=optimizer.init(params),
            obs_stats=normalize.init_stats((obs_size,)),
            return_stats=normalize.init_stats(),
            rollout=rollout.RolloutCarry(envs.reset(env, env_key, E), jnp.zeros((E,)), rollout_key),
            key=key,
            iteration=jnp.zeros((), jnp.int32),
            env_steps=jnp.zeros((), jnp.int32),
            hparams=hp,
        )

    def frozen_stats(state: TrainState):
        """The observation statistics the network sees (None: observations are not normalised)."""
        return state.obs_stats if config.normalize_observations else None

    def build_batch(state: TrainState, traj: rollout.Trajectory, log_std) -> tuple[losses.LossInputs, Any]:
        """Targets, windows and clip references of every sample, in sample-major layout [N = T * E, S]."""
        hp, p = state.hparams, state.params["net"]
        obs = observe(frozen_stats(state), traj.obs, hp.obs_clip)
        next_obs = observe(frozen_stats(state), traj.step.next_obs, hp.obs_clip)
        rewards = traj.step.reward
        if config.normalize_rewards:
            rewards = normalize.scale(state.return_stats, rewards, hp.reward_clip)
        encoded = net.encode(p, obs)
        values = net.value(p, encoded)
        next_values = net.value(p, net.encode(p, next_obs))
        terminated, truncated = traj.step.terminated, traj.step.truncated
        if shape.bootstrap_truncation != (True,):  # an agent's time-limit cut may end the return as a termination
            cut = truncated & ~hp.bootstrap_truncation
            terminated, truncated = terminated | cut, truncated & ~cut
        advantages = targets.gae(rewards, values, next_values, terminated, truncated, hp.gamma, hp.gae_lambda)
        returns = advantages + values
        if config.normalize_advantages and batch_advantages:
            standardized = standardize(advantages)
            advantages = jnp.where(hp.minibatch_advantages, advantages, standardized) if minibatch_advantages \
                else standardized
        reward_old = net.reward(p, encoded, traj.action) if use_reward else jnp.zeros_like(values)
        reward_targets = rewards
        if use_reward:
            standardized = (rewards - jnp.mean(rewards)) / (jnp.std(rewards) + 1e-8)
            reward_targets = jnp.where(hp.standardize_reward_target, standardized, rewards)

        def win(x):
            return targets.windows(x, num_states)

        actions = win(traj.action)
        flat_obs = targets.samples(obs)
        logp_old, value_old, reward_old = win(traj.logp), win(values), win(reward_old)
        refs = (logp_old, value_old, reward_old)
        if shape.ungrounded:
            ref_logp, ref_value, ref_reward = losses.ungrounded_references(
                net, p, flat_obs, actions, log_std, num_states, use_reward
            )
            ungrounded = (ref_logp, ref_value, ref_reward if use_reward else reward_old)
            refs = tuple(jnp.where(hp.ungrounded, u, g) for u, g in zip(ungrounded, refs, strict=True))
        batch = losses.LossInputs(
            obs=flat_obs,
            actions=actions,
            advantages=win(advantages),
            returns=win(returns),
            rewards=win(reward_targets),
            logp_old=logp_old,
            mask=targets.mask_windows(traj.step.terminated | traj.step.truncated, num_states),
            ref_logp=refs[0],
            ref_value=refs[1],
            ref_reward=refs[2],
        )
        return batch, explained_variance(values, returns)

    def update(state: TrainState, batch: losses.LossInputs, scheduled_log_std, learning_rate, key):
        """K epochs of shuffled minibatches; returns new params, optimiser state and mean metrics."""
        hp = state.hparams
        agent_optimizer = make_optimizer(hp.max_grad_norm, learning_rate)  # this agent's traced clip and rate
        loss_params = losses.LossParams.from_hyperparams(hp)
        if not shape.real_state_full:  # no agent of the program chooses: the plain mean, without a select
            loss_params = loss_params._replace(real_state_full=False)
        if not shape.stop_encoder_gradients:
            loss_params = loss_params._replace(encoder_model_gradients=True)
        if not (learned_std and scheduled_std):
            loss_params = loss_params._replace(learned_std=True)
        if settings.regression != "either":
            loss_params = loss_params._replace(huber=True)
        grad_fn = jax.grad(losses.ppn_loss, has_aux=True)

        def minibatch_step(carry: Optimised, minibatch) -> tuple[Optimised, tuple[losses.LossMetrics, jax.Array]]:
            if config.minibatch_gather == "index":  # `minibatch` is this step's [N / M] sample indices
                minibatch = jax.tree.map(lambda x: x[minibatch], batch)
            if config.normalize_advantages and minibatch_advantages:
                # Each sample's own advantage (depth 0) sets the scale, as in PPO2's minibatch standardisation.
                advantages = minibatch.advantages
                standardized = standardize(advantages, advantages[:, 0])
                minibatch = minibatch._replace(advantages=jnp.where(hp.minibatch_advantages, standardized, advantages)
                                               if batch_advantages else standardized)
            grads, metrics = grad_fn(carry.params, minibatch, scheduled_log_std, net, settings, loss_params)
            updates, opt_state = agent_optimizer.update(grads, carry.opt_state)
            # The norm of the flat vector that the clip reads: one reduction, which XLA shares with the clip's.
            grad_norm = optax.global_norm(ravel_pytree(grads)[0])
            return Optimised(optax.apply_updates(carry.params, updates), opt_state), (metrics, grad_norm)

        def epoch(carry: Optimised, epoch_key):
            order = jax.random.permutation(epoch_key, T * E)
            if config.minibatch_gather == "index":
                return jax.lax.scan(minibatch_step, carry, order.reshape((M, -1)))
            minibatches = jax.tree.map(lambda x: x[order].reshape((M, -1) + x.shape[1:]), batch)
            return jax.lax.scan(minibatch_step, carry, minibatches)

        done, (metrics, grad_norms) = jax.lax.scan(
            epoch, Optimised(state.params, state.opt_state), jax.random.split(key, config.num_epochs)
        )
        mean = jax.tree.map(lambda x: jnp.mean(x, axis=(0, 1)), metrics)
        return done.params, done.opt_state, mean, jnp.mean(grad_norms)

    def iteration(state: TrainState) -> tuple[TrainState, IterationMetrics]:
        hp = state.hparams
        key, update_key = jax.random.split(state.key)
        scheduled, acting = current_log_std(state)
        log_std = jnp.broadcast_to(acting, (action_size,))
        carry, traj = rollout.collect(
            env, net, state.params, frozen_stats(state), log_std, state.rollout,
            unroll_length=T, episode_length=config.episode_length, gamma=hp.gamma, obs_clip=hp.obs_clip,
            reset_states=config.reset_states,
        )
        batch, explained_var = build_batch(state, traj, log_std)
        progress = state.iteration / hp.num_iterations
        learning_rate = hp.learning_rate * (1.0 - progress if config.anneal_lr else 1.0)
        params, opt_state, loss_metrics, grad_norm = update(state, batch, scheduled, learning_rate, update_key)

        finished = traj.step.finished_length > 0
        episodes = jnp.sum(finished)
        env_steps = state.env_steps + T * E
        new_state = state.replace(
            params=params,
            opt_state=opt_state,
            obs_stats=normalize.update_stats(state.obs_stats, traj.obs)
            if config.normalize_observations else state.obs_stats,
            return_stats=normalize.update_stats(state.return_stats, traj.discounted_return)
            if config.normalize_rewards else state.return_stats,
            rollout=carry,
            key=key,
            iteration=state.iteration + 1,
            env_steps=env_steps,
        )
        metrics = IterationMetrics(
            loss=loss_metrics,
            grad_norm=grad_norm,
            explained_variance=explained_var,
            learning_rate=learning_rate,
            policy_std=jnp.mean(jnp.exp(log_std)),
            episode_return=jnp.sum(traj.step.finished_return) / jnp.maximum(episodes, 1),
            episode_length=jnp.sum(traj.step.finished_length) / jnp.maximum(episodes, 1),
            episodes=episodes,
            return_in_progress=jnp.mean(carry.env_state.episode_return),
            env_steps=env_steps,
            finite=jnp.isfinite(loss_metrics.total) & all_finite(params),
        )
        return new_state, metrics

    def run(state: TrainState, num_iterations: int):
        return jax.lax.scan(lambda s, _: iteration(s), state, None, length=num_iterations)

    def train_chunk(state: TrainState):
        return run(state, config.iterations_per_chunk)

    def train(key, hp: HyperParams | None = None):
        return run(init(key, hp), config.num_iterations)

    return Trainer(config=config, env=env, obs_size=obs_size, action_size=action_size, network=net, init=init,
                   iteration=iteration, train_chunk=train_chunk, train=train)
