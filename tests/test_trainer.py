"""Whole training runs on the toy task: learning, determinism, and seed-vmap equivalence."""

import jax
import numpy as np
import pytest

from ppn_jax import Config, make_train

TOY = Config(task="toy_balance", num_envs=16, unroll_length=32, num_minibatches=4, episode_length=100,
             iterations_per_chunk=10, total_steps=16 * 32 * 20)


@pytest.mark.parametrize("variant", [
    dict(algo="ppo2"),
    dict(algo="ppo2", network="baselines", std_mode="learned"),
    dict(algo="ppo2", network="baselines", std_mode="learned", network_init="orthogonal", regression_loss="squared",
         advantage_scope="minibatch", bootstrap_truncation=False),
    dict(algo="ppn", depth=2),
    dict(algo="ppn", depth=2, clipping="ungrounded"),
    dict(algo="ppn", depth=2, network_dtype="bfloat16"),
], ids=["ppo2", "ppo2-baselines-net", "ppo2-baselines-config", "ppn-d2", "ppn-d2-ungrounded", "ppn-d2-bfloat16"])
def test_short_run_learns_past_what_a_random_policy_gets(variant):
    trainer = make_train(TOY.replace(**variant))
    _, metrics = jax.jit(trainer.train)(jax.random.PRNGKey(0))
    returns = np.asarray(metrics.episode_return)
    # The first iteration acts nearly at random (policy mean ~ 0): episodes fall after a few dozen steps.
    assert returns[0] < 40
    assert returns[-5:].mean() > 80, returns


def small(**changes):
    return TOY.replace(total_steps=16 * 32 * 2, iterations_per_chunk=2, **changes)


@pytest.mark.parametrize("variant", [dict(algo="ppo2"), dict(algo="ppn", depth=2)], ids=["ppo2", "ppn"])
def test_same_seed_same_result_and_vmapped_seed_equals_single_run(variant):
    trainer = make_train(small(**variant))
    train = jax.jit(trainer.train)
    single = [train(jax.random.PRNGKey(k)) for k in (3, 4)]
    again = train(jax.random.PRNGKey(3))
    for a, b in zip(jax.tree.leaves(single[0]), jax.tree.leaves(again), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))

    # Batched kernels round differently from unbatched ones, so allow float noise; a clip fraction counts
    # comparisons, and a borderline one may flip.
    batched = jax.jit(jax.vmap(trainer.train))(jax.vmap(jax.random.PRNGKey)(np.array([3, 4])))
    for k in range(2):
        leaves = jax.tree_util.tree_flatten_with_path(single[k])[0]
        for (path, a), b in zip(leaves, jax.tree.leaves(batched), strict=True):
            atol = 2e-3 if "clip_frac" in jax.tree_util.keystr(path) else 2e-5
            np.testing.assert_allclose(np.asarray(a), np.asarray(b)[k], rtol=2e-4, atol=atol)


def test_minibatches_gathered_by_index_train_as_the_permuted_copy():
    config = small(algo="ppn", depth=2)
    copied = jax.jit(make_train(config).train)(jax.random.PRNGKey(1))
    indexed = jax.jit(make_train(config.replace(minibatch_gather="index")).train)(jax.random.PRNGKey(1))
    for a, b in zip(jax.tree.leaves(copied), jax.tree.leaves(indexed), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)


def test_hyperparameters_can_be_vmapped_without_recompiling():
    from ppn_jax import hyperparams

    config = small(algo="ppo2")
    trainer = make_train(config)
    hp = hyperparams(config)
    stacked = jax.tree.map(lambda x: np.stack([x, x]), hp)._replace(learning_rate=np.array([3e-4, 0.0], np.float32))
    keys = jax.vmap(jax.random.PRNGKey)(np.array([0, 0]))
    state, _ = jax.jit(jax.vmap(trainer.train))(keys, stacked)
    init = jax.jit(jax.vmap(trainer.init))(keys, stacked)
    moved = [float(np.max(np.abs(a - b))) for a, b in zip(jax.tree.leaves(state.params),
                                                          jax.tree.leaves(init.params), strict=True)]
    frozen = [float(np.max(np.abs(a[1] - b[1]))) for a, b in zip(jax.tree.leaves(state.params),
                                                                 jax.tree.leaves(init.params), strict=True)]
    assert max(moved) > 0 and max(frozen) == 0.0  # learning rate 0 leaves agent 1's parameters untouched


def test_runs_sharing_one_program_train_as_they_would_alone():
    """PPO2, PPN d=1 and ungrounded PPN d=2 on one vmapped axis, in a program sized for d=2, each give their own
    run's result (within float noise: the shared program's kernels have other shapes)."""
    from ppn_jax import hyperparams

    runs = [small(algo="ppo2"), small(algo="ppn", depth=1), small(algo="ppn", depth=2, clipping="ungrounded")]
    shared = make_train(runs[0], tuple(runs[1:]))
    keys = jax.vmap(jax.random.PRNGKey)(np.array([5, 5, 5]))
    stacked = jax.tree.map(lambda *xs: np.stack(xs), *[hyperparams(c) for c in runs])
    state, metrics = jax.jit(jax.vmap(shared.train))(keys, stacked)
    assert metrics.loss.policy.shape[-1] == 3
    for k, config in enumerate(runs):
        alone, alone_metrics = jax.jit(make_train(config).train)(jax.random.PRNGKey(5))
        for a, b in zip(jax.tree.leaves(alone.params), jax.tree.leaves(state.params), strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b)[k], rtol=2e-4, atol=2e-5)
        np.testing.assert_allclose(alone_metrics.episode_return, metrics.episode_return[k], rtol=1e-4)
        np.testing.assert_allclose(alone_metrics.loss.total, metrics.loss.total[k], rtol=1e-3, atol=1e-5)


def test_runs_differing_in_loss_std_init_and_advantage_choices_share_one_program():
    """The rungs from OpenAI baselines' PPO2 towards the paper's settings (std mode, value loss, time-limit
    bootstrap, advantage scope, initialisation) are variant fields: on one vmapped axis each agent trains as its own
    run alone (within float noise)."""
    from ppn_jax import hyperparams

    baselines = small(algo="ppo2", network="baselines", std_mode="learned", regression_loss="squared",
                      bootstrap_truncation=False, advantage_scope="minibatch", network_init="orthogonal")
    runs = [baselines, baselines.replace(std_mode="schedule"), baselines.replace(regression_loss="huber"),
            baselines.replace(bootstrap_truncation=True, advantage_scope="batch"),
            baselines.replace(network_init="lecun")]
    shared = make_train(runs[0], tuple(runs[1:]))
    keys = jax.vmap(jax.random.PRNGKey)(np.full(len(runs), 7))
    stacked = jax.tree.map(lambda *xs: np.stack(xs), *[hyperparams(c) for c in runs])
    state, metrics = jax.jit(jax.vmap(shared.train))(keys, stacked)
    for k, config in enumerate(runs):
        alone, alone_metrics = jax.jit(make_train(config).train)(jax.random.PRNGKey(7))
        assert ("log_std" in alone.params) == (config.std_mode == "learned")
        own = {name: jax.tree.map(lambda x, k=k: x[k], state.params[name]) for name in alone.params}
        for a, b in zip(jax.tree.leaves(alone.params), jax.tree.leaves(own), strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-4, atol=2e-5)
        np.testing.assert_allclose(alone_metrics.policy_std, metrics.policy_std[k], rtol=1e-5)
        np.testing.assert_allclose(alone_metrics.loss.total, metrics.loss.total[k], rtol=1e-3, atol=1e-5)


def test_runs_of_other_lengths_compile_to_one_program():
    """total_steps enters the chunk as an argument (the schedules' length), so a longer run, or a resume that
    extends one, finds its program in the compilation cache."""
    import jax.numpy as jnp

    def lowered(total_steps):
        trainer = make_train(small().replace(total_steps=total_steps))
        state = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
        return jax.jit(trainer.train_chunk).lower(state).as_text(), state.hparams

    (short, short_hp), (long, long_hp) = lowered(16 * 32 * 2), lowered(16 * 32 * 40)
    assert short == long
    assert short_hp.total_steps.dtype == long_hp.total_steps.dtype == jnp.float32
