"""The transition-ablation action selection: repeat repeats, trajectory calls the core module d times."""

import concurrent.futures

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ppn_jax import core, envs, evaluate, tasks
from ppn_jax.evaluate import make_planner, run_episodes
from ppn_jax.networks import make_network
from ppn_jax.program import agent_seeds

OBS, ACT, D = 3, 2, 4


def setup():
    net = make_network("ppn", ACT, hidden_size=16)
    k1, k2 = jax.random.split(jax.random.PRNGKey(0))
    return net, net.init(k1, jnp.zeros(OBS), jnp.zeros(ACT)), jax.random.normal(k2, (5, OBS))


def test_repeat_plans_one_sampled_action_d_times():
    net, params, obs = setup()
    plan = make_planner("repeat", net, D, deterministic=False)(params, None, obs, 10.0, jnp.zeros(ACT),
                                                              jax.random.PRNGKey(1))
    assert plan.shape == (5, D, ACT)
    np.testing.assert_array_equal(plan, jnp.repeat(plan[:, :1], D, axis=1))
    mean = net.policy_mean(params, net.encode(params, obs))
    assert float(jnp.max(jnp.abs(plan[:, 0] - mean))) > 0.1  # sampled, not the mean


def test_trajectory_calls_the_core_module_d_times_along_its_own_samples():
    net, params, obs = setup()
    calls = []

    def counting_transition(p, s, a):
        calls.append(1)
        return net.transition(p, s, a)

    counted = net._replace(transition=counting_transition)
    key = jax.random.PRNGKey(2)
    plan = make_planner("trajectory", counted, D, deterministic=False)(params, None, obs, 10.0, jnp.zeros(ACT), key)
    assert len(calls) == D and plan.shape == (5, D, ACT)
    # the same plan by hand: sample from the predicted policy, step the core module with that sample
    state = net.encode(params, obs)
    for i in range(D):
        out = core.core_step(net, params, state, plan[:, i])
        step_key = key if i == 0 else jax.random.fold_in(key, i)
        expected = out.mean + jax.random.normal(step_key, out.mean.shape)  # std exp(0) = 1
        np.testing.assert_allclose(plan[:, i], expected, rtol=1e-5, atol=1e-6)
        state = out.next_state


def test_mpc_deterministic_plan_is_the_policy_mean():
    net, params, obs = setup()
    plan = make_planner("mpc", net, 1, deterministic=True)(params, None, obs, 10.0, jnp.zeros(ACT),
                                                          jax.random.PRNGKey(3))
    np.testing.assert_allclose(plan[:, 0], net.policy_mean(params, net.encode(params, obs)), rtol=1e-6)


def test_at_depth_one_the_three_modes_take_the_same_actions():
    net, params, obs = setup()
    key = jax.random.PRNGKey(5)
    plans = [make_planner(mode, net, 1, deterministic=False)(params, None, obs, 10.0, jnp.zeros(ACT), key)
             for mode in ("mpc", "trajectory", "repeat")]
    for plan in plans[1:]:
        np.testing.assert_allclose(plan, plans[0], rtol=1e-6)


@pytest.mark.parametrize("mode", ["mpc", "trajectory", "repeat"])
def test_run_episodes_counts_only_the_first_episode(mode):
    env = tasks.make_env("toy_balance")
    net = make_network("ppn", env.action_size, hidden_size=16)
    params = net.init(jax.random.PRNGKey(0), jnp.zeros(envs.observation_size(env)), jnp.zeros(env.action_size))
    results = jax.jit(lambda key: run_episodes(env, net, params, None, jnp.zeros(2), key, mode=mode, depth=3,
                                               num_episodes=6, episode_length=50))(jax.random.PRNGKey(4))
    assert results.returns.shape == (6,)
    assert np.all(results.lengths >= 1) and np.all(results.lengths <= 50)
    assert np.all(results.returns <= results.lengths)  # reward <= 1 per step


def test_run_seeds_compiles_once_for_many_runs_of_one_task():
    # Loaded twice (as a sweep's ablation loads each run), the env and network are the same objects, so the second
    # run's evaluation reuses the first one's program. The first evaluates as the training command's final
    # evaluation does (log-std [N], no mode named), the second as the evaluation command (a loaded run's [N, A], mpc
    # at the run's depth): one program, which a process compiles once.
    env, net = tasks.make_env("toy_balance"), make_network("ppn", 2, hidden_size=16)
    assert env is tasks.make_env("toy_balance") and net is make_network("ppn", 2, hidden_size=16)
    seeds = 3
    params = jax.vmap(lambda k: net.init(k, jnp.zeros(envs.observation_size(env)), jnp.zeros(2)))(
        jax.random.split(jax.random.PRNGKey(0), seeds))
    seeds_ = agent_seeds(7, seeds)
    options = dict(num_episodes=4, episode_length=30, deterministic=False)
    before = len(evaluate._PROGRAMS)
    first = evaluate.run_seeds(env, net, params, None, np.full(seeds, -0.5, np.float32), jnp.full(seeds, 10.0),
                               seeds_, **options)
    other = jax.tree.map(lambda x: x + 0.1, params)
    second = evaluate.run_seeds(env, net, other, None, np.full((seeds, 2), -0.5, np.float32), jnp.full(seeds, 10.0),
                                seeds_, mode="mpc", depth=2, **options)
    assert len(evaluate._PROGRAMS) == before + 1
    assert first.returns.shape == second.returns.shape == (seeds, 4)
    expected = run_episodes(env, net, jax.tree.map(lambda x: x[1], other), None, jnp.full(2, -0.5),
                            jax.random.PRNGKey(8), **options)  # seed 8: the second of 7, 8, 9
    np.testing.assert_allclose(second.returns[1], expected.returns, rtol=1e-5)


@pytest.mark.parametrize("runs", [1, 2])
def test_the_final_evaluation_compiles_while_training_under_the_arguments_it_is_called_with(tmp_path, monkeypatch,
                                                                                           runs):
    # The program begun beside training is for stand-ins of the final state; the evaluation finds it only where
    # the stand-ins' arguments match the real ones exactly (shapes, dtypes, placement), alone and for runs sharing
    # a program (whose final state is copied to the host once). An unusual episode length keeps the key new.
    from ppn_jax import Config
    from ppn_jax.runner import train_runs

    begun = []
    real_begin = evaluate.begin_run_seeds_compile
    monkeypatch.setattr(evaluate, "begin_run_seeds_compile", lambda *a, **k: begun.append(1) or real_begin(*a, **k))
    base = Config(task="toy_balance", num_envs=8, num_minibatches=2, unroll_length=16, total_steps=8 * 16 * 3,
                  iterations_per_chunk=1, seeds=2, episode_length=37 + runs, eval_episodes=2, progress=False,
                  run_dir=str(tmp_path))
    configs = [base.replace(seed=10 * k, run_name=f"run{k}") for k in range(runs)]
    before = len(evaluate._PROGRAMS)
    summaries = train_runs(configs)
    assert len(begun) == runs  # one begun per run; the second run's finds the first one's pending
    assert len(evaluate._PROGRAMS) == before + 1  # and the evaluations ran it rather than compiling their own
    assert all(not isinstance(p, concurrent.futures.Future) for p in evaluate._PROGRAMS.values())
    assert all(s["eval_s"] >= 0 and len(s["eval_return_by_seed"]) == 2 for s in summaries)


def test_evaluations_during_training_keep_the_best_checkpoint_as_a_run_directory(tmp_path):
    """eval_every evaluates at its iterations and at the end into evaluations.jsonl; best/ holds the state of the
    best mean return, loads as a run directory, and a resume drops the evaluations after its checkpoint."""
    import json
    import os

    from ppn_jax import Config, load_policy
    from ppn_jax.policy import load_agents
    from ppn_jax.runlog import EVALUATIONS_FILE
    from ppn_jax.runner import train_runs

    config = Config(task="toy_balance", algo="ppo2", num_envs=8, num_minibatches=2, unroll_length=16,
                    total_steps=8 * 16 * 6, iterations_per_chunk=1, checkpoint_every=2, eval_every=2, seeds=2,
                    episode_length=40, eval_episodes=2, progress=False, run_dir=str(tmp_path), run_name="run")
    (summary,) = train_runs([config])
    run_dir = os.path.join(str(tmp_path), "run")
    with open(os.path.join(run_dir, EVALUATIONS_FILE)) as f:
        rows = [json.loads(line) for line in f]
    assert [r["iteration"] for r in rows] == [2, 4, 6]
    assert rows[-1]["eval_mean_return"] == summary["eval_mean_return"]  # the last is the final evaluation
    best = max(rows, key=lambda r: r["eval_mean_return"])
    agents = load_agents(os.path.join(run_dir, "best"))
    assert agents.iteration == best["iteration"]
    load_policy(os.path.join(run_dir, "best"), seed=1)

    with open(os.path.join(run_dir, EVALUATIONS_FILE), "a") as f:  # as if killed after evaluating iteration 8
        f.write(json.dumps({**rows[-1], "iteration": 8}) + "\n")
    train_runs([config.replace(total_steps=8 * 16 * 8)], resume_dirs=[run_dir])
    with open(os.path.join(run_dir, EVALUATIONS_FILE)) as f:
        assert [json.loads(line)["iteration"] for line in f] == [2, 4, 6, 8]


def test_eval_every_is_checked_before_anything_compiles():
    from ppn_jax import Config, ConfigError, validate

    with pytest.raises(ConfigError, match="eval_every=3 is not accepted; it must be a multiple of "
                                          "iterations_per_chunk=2"):
        validate(Config(eval_every=3, iterations_per_chunk=2))
    with pytest.raises(ConfigError, match="eval_every=2 is not accepted with eval_episodes=0"):
        validate(Config(eval_every=2, iterations_per_chunk=2, eval_episodes=0))
