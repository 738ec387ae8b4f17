"""Evaluation episodes with the three action-selection modes of the paper's transition ablation.

- ``mpc``: the policy acts on the real observation every step (the usual behaviour).
- ``trajectory``: every d steps, encode the real observation and roll the core module forward d steps, each action
  drawn from the policy predicted at the predicted state; execute those d actions.
- ``repeat``: every d steps, draw one action from the policy and execute it d times.

A planner maps (params, obs_stats, raw obs [E, O], obs_clip, log_std [A], key) to a plan of actions [E, d, A]
(obs_stats None: observations not normalised); `run_episodes` executes plans in the MJX task. All pure and
jit-able.
"""

from __future__ import annotations

import concurrent.futures
import os
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ppn_jax import compiling, core, distribution, envs, normalize, parallel, tasks
from ppn_jax.config import Config
from ppn_jax.errors import CommandParser
from ppn_jax.networks import Network, act, observe
from ppn_jax.program import agent_seeds

MODES = ("mpc", "trajectory", "repeat")


def _draw(key, mean, log_std, deterministic: bool):
    return mean if deterministic else distribution.sample(key, mean, log_std)


def make_planner(mode: str, net: Network, depth: int, deterministic: bool) -> Callable:
    """The plan of the next `depth` actions (1 for mpc): (params, obs_stats, obs [E, O], obs_clip, log_std, key) ->
    [E, d, A]."""
    if mode == "mpc":

        def plan(params, obs_stats, obs, obs_clip, log_std, key):
            return _draw(key, act(net, params, obs_stats, obs, obs_clip), log_std, deterministic)[:, None]

    elif mode == "repeat":

        def plan(params, obs_stats, obs, obs_clip, log_std, key):
            action = _draw(key, act(net, params, obs_stats, obs, obs_clip), log_std, deterministic)
            return jnp.repeat(action[:, None], depth, axis=1)

    elif mode == "trajectory":
        if net.transition is None:
            raise ValueError("trajectory planning needs a network with a transition model (network 'ppn')")

        def plan(params, obs_stats, obs, obs_clip, log_std, key):
            state, actions = net.encode(params, observe(obs_stats, obs, obs_clip)), []
            for i in range(depth):  # d calls of the core module per real observation
                mean = net.policy_mean(params, state)
                # The first action's key is mpc's and repeat's, so at d = 1 the three modes take the same actions.
                action = _draw(key if i == 0 else jax.random.fold_in(key, i), mean, log_std, deterministic)
                state = core.core_step(net, params, state, action).next_state
                actions.append(action)
            return jnp.stack(actions, axis=1)

    else:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    return plan


class EpisodeResults(NamedTuple):
    returns: jax.Array  # [N] raw return of each env's first episode
    lengths: jax.Array  # [N]


class _EvalCarry(NamedTuple):
    env_state: envs.EnvState
    plan: jax.Array  # [N, d, A]
    alive: jax.Array  # [N] bool, first episode still running
    returns: jax.Array
    lengths: jax.Array
    key: jax.Array


def run_episodes(
    env,
    net: Network,
    params,
    obs_stats: normalize.RunningStats | None,
    log_std: jax.Array,
    key: jax.Array,
    *,
    mode: str = "mpc",
    depth: int = 1,
    num_episodes: int = 10,
    episode_length: int = 1000,
    deterministic: bool = False,
    obs_clip: float = 10.0,
) -> EpisodeResults:
    """Run `num_episodes` episodes in parallel from fresh resets; actions are clipped to [-1, 1] for the env.

    params: the network parameters; obs_stats: the frozen observation statistics (None: no normalisation).
    """
    horizon = 1 if mode == "mpc" else depth
    planner = make_planner(mode, net, horizon, deterministic)
    log_std = jnp.broadcast_to(log_std, (env.action_size,))
    reset_key, key = jax.random.split(key)
    env_state = envs.reset(env, reset_key, num_episodes)
    first_states = env_state.inner
    zeros = jnp.zeros((num_episodes,))

    def one_step(carry: _EvalCarry, t):
        key, plan_key = jax.random.split(carry.key)
        plan = jax.lax.cond(
            t % horizon == 0,
            lambda: planner(params, obs_stats, carry.env_state.obs, obs_clip, log_std, plan_key),
            lambda: carry.plan,
        )
        action = jnp.clip(plan[:, t % horizon], -1.0, 1.0)
        # Only each env's first episode counts, so an env that ended restarts from its first state (no fresh reset).
        env_state, result = envs.step(env, carry.env_state, action, first_states, episode_length)
        alive = carry.alive & ~(result.terminated | result.truncated)
        return _EvalCarry(
            env_state, plan, alive,
            carry.returns + jnp.where(carry.alive, result.reward, 0.0),
            carry.lengths + carry.alive,
            key,
        ), None

    plan0 = jnp.zeros((num_episodes, horizon, env.action_size))
    carry = _EvalCarry(env_state, plan0, jnp.ones((num_episodes,), bool), zeros, zeros, key)
    carry, _ = jax.lax.scan(one_step, carry, jnp.arange(episode_length))
    return EpisodeResults(carry.returns, carry.lengths)


def run_seeds(env, net: Network, params, obs_stats, log_std, obs_clip, seeds, **episode_options) -> EpisodeResults:
    """`run_episodes` for every seed at once, on the host afterwards: params, obs_stats (or None), log_std ([N] or
    [N, A]), obs_clip and seeds ([N] uint32, `program.agent_seeds`: seed s runs with the key
    `jax.random.PRNGKey(s)`) have a leading seed axis [N, ...]; results are [N, episodes].

    The program is kept per (env, net, options, argument shapes and shardings): the runs of one shared training
    program, or of one task and depth in a sweep's ablation, evaluate with one compilation (minutes saved on an MJX
    task), and one that `begin_run_seeds_compile` began is waited for rather than compiled again."""
    call = _seeds_call(env, net, (params, obs_stats, log_std, obs_clip, seeds), episode_options)
    program = _PROGRAMS.get(call.signature)
    if isinstance(program, concurrent.futures.Future):
        # a compile that failed on the other thread is done again here, where its error reaches the caller
        program = program.result() if program.exception() is None else None
    if program is None:
        program = call.lower().compile()
    _PROGRAMS[call.signature] = program
    return parallel.to_host(program.call(*call.args))


def begin_run_seeds_compile(pool: concurrent.futures.Executor, env, net: Network, params, obs_stats, log_std, obs_clip,
                            seeds, **episode_options) -> None:
    """Begin `run_seeds`' program for arguments like these (the same pytrees, shapes, dtypes and placement; their
    values are not read): traced and lowered on this thread, under its JAX settings, then compiled by XLA on
    `pool`, which holds no Python lock meanwhile. A later `run_seeds` with such arguments waits for that compile;
    nothing is begun where the program is kept already."""
    call = _seeds_call(env, net, (params, obs_stats, log_std, obs_clip, seeds), episode_options)
    if call.signature not in _PROGRAMS:
        _PROGRAMS[call.signature] = pool.submit(call.lower().compile)


class _SeedsCall(NamedTuple):
    signature: tuple  # what the compiled program depends on: its key in _PROGRAMS
    args: tuple  # run_seeds' arguments as the program takes them
    lower: Callable[[], compiling.Lowered]


def _seeds_call(env, net: Network, args: tuple, episode_options: dict) -> _SeedsCall:
    """run_seeds' arguments as its program takes them, the program's key among `_PROGRAMS` and its lowering."""
    # mpc plans one step at any depth, and an unnamed mode is mpc: one program for all of them
    if episode_options.setdefault("mode", "mpc") == "mpc":
        episode_options["depth"] = 1
    options = tuple(sorted(episode_options.items()))
    params, obs_stats, log_std, obs_clip, seeds = args
    if np.ndim(log_std) == 1:  # a scheduled log-std per seed: as a learned one's [N, A], so both share a program
        xp = np if isinstance(log_std, np.ndarray) else jnp
        log_std = xp.broadcast_to(log_std[:, None], (len(seeds), env.action_size))
    args = (params, obs_stats, log_std, obs_clip, seeds)
    leaves, tree = jax.tree.flatten(args)
    signature = (env, net, options, tree,
                 tuple((np.shape(x), getattr(x, "dtype", type(x)), getattr(x, "sharding", None)) for x in leaves))

    def lower() -> compiling.Lowered:
        return compiling.lower_program(_seeds_program(env, net, options), args)

    return _SeedsCall(signature, args, lower)


# run_seeds' programs of this process by their signature: compiled, or a Future of one compiling on another thread
_PROGRAMS: dict = {}


def _seeds_program(env, net: Network, episode_options: tuple) -> Callable:
    def one_seed(params, stats, log_std, obs_clip, seed):
        return run_episodes(env, net, params, stats, log_std, jax.random.PRNGKey(seed), obs_clip=obs_clip,
                            **dict(episode_options))

    return jax.vmap(one_seed)


def evaluate_agents(agents, mode: str, depth: int, episodes: int, deterministic: bool, env=None) -> dict:
    """Every seed of loaded `agents` (`policy.load_agents`) for `episodes` episodes in `mode`: a JSON-ready report
    with the returns and lengths of every episode and the mean and std over seeds of each seed's mean return.
    env: the environment object a run trained on through `make_train(config, env=...)` (default: its task's)."""
    config = agents.config
    seeds = agent_seeds(agents.seeds[0] + 20_000, len(agents.seeds))
    env = env or tasks.make_env(config.task)
    results = run_seeds(env, agents.network, agents.params, agents.obs_stats, agents.log_std, agents.obs_clip, seeds,
                        mode=mode, depth=depth, num_episodes=episodes, episode_length=config.episode_length,
                        deterministic=deterministic)
    per_seed = results.returns.mean(axis=1)
    return {
        "task": config.task, "algo": config.algo, "iteration": agents.iteration, "mode": mode, "depth": depth,
        "deterministic": deterministic, "episodes": episodes,
        "returns_by_seed": {str(s): results.returns[k].tolist() for k, s in enumerate(agents.seeds)},
        "lengths_by_seed": {str(s): results.lengths[k].tolist() for k, s in enumerate(agents.seeds)},
        "mean_return_by_seed": {str(s): float(per_seed[k]) for k, s in enumerate(agents.seeds)},
        "mean_return": float(per_seed.mean()),
        "std_return": float(per_seed.std()),
    }


def evaluate_final(trainer, config: Config, state) -> dict:
    """Deterministic mpc episodes of every seed's final policy (vmapped over seeds) of the run `config`, from the
    `evaluated_part` of its agents' state."""
    results = run_seeds(trainer.env, trainer.network, **_evaluation_args(config, state))
    per_seed = results.returns.mean(axis=1)
    return {
        "eval_return_by_seed": {str(config.seed + k): float(v) for k, v in enumerate(per_seed)},
        "eval_mean_return": float(per_seed.mean()),
        "eval_std_return": float(per_seed.std()),
    }


def evaluated_part(state):
    """The part of a (stacked) state that the final evaluation reads."""
    return state.replace(opt_state=None, return_stats=None, rollout=None, key=None, iteration=None)


def _evaluation_args(config: Config, state) -> dict:
    """`run_seeds`' arguments for the final evaluation of the run `config` from its agents' `evaluated_part`
    state, copied to the host where this process holds it whole (so that the log-std is read there, compiling no
    small program); a state spread over processes keeps its global arrays."""
    from ppn_jax.trainer import current_log_std

    state = parallel.on_host(state)
    xp = np if parallel.held_here(state.env_steps) else jnp
    return {"params": state.params["net"], "obs_stats": state.obs_stats if config.normalize_observations else None,
            "log_std": current_log_std(state, xp)[1], "obs_clip": state.hparams.obs_clip,
            "seeds": agent_seeds(config.seed + 10_000, config.seeds), "num_episodes": config.eval_episodes,
            "episode_length": config.episode_length, "deterministic": True}


def compile_final_evaluations(pool: concurrent.futures.Executor, trainer, members: list, state) -> None:
    """Begin the final evaluations' programs (`begin_run_seeds_compile`) while training runs, for stand-ins of the runs'
    final states: arrays of ones of the shapes and dtypes of `state`'s evaluated part, taken by each of `members`
    (the runner's runs: `.config`, `.take`) as the runner takes the final state, so that the evaluation finds them
    under its own arguments."""
    part = evaluated_part(state)
    if not all(parallel.held_here(x) for x in jax.tree.leaves(part)):
        return  # spread over processes: compiled by every process at the end, as the evaluation's collectives need
    stand_in = jax.tree.map(lambda x: np.ones(x.shape, x.dtype), part)  # ones: the log-std schedule divides by one
    for m in members:
        if m.config.eval_episodes:
            begin_run_seeds_compile(pool, trainer.env, trainer.network, **_evaluation_args(m.config, m.take(stand_in)))


def main(argv: list[str] | None = None) -> int:
    """`python -m ppn_jax.evaluate RUN_DIR [--episodes N] [--mode M] [--depth d] [--deterministic] [--render]`."""
    import json
    import sys

    from ppn_jax.checkpoint import CheckpointError
    from ppn_jax.config import ConfigError
    from ppn_jax.policy import load_agents
    from ppn_jax.render import can_render_html, episode_states, render_html, render_mp4
    from ppn_jax.rundir import describe_os_error
    from ppn_jax.runlog import write_json

    parser = CommandParser(prog="python -m ppn_jax.evaluate", description="Evaluate a run's checkpoint.")
    parser.add_argument("run_dir", help="the run directory to evaluate")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per seed")
    parser.add_argument("--mode", choices=MODES, default="mpc", help="action selection (transition ablation)")
    parser.add_argument("--depth", type=int, default=None, help="plan length d for trajectory/repeat (default: the "
                        "run's depth, 1 for ppo2)")
    parser.add_argument("--deterministic", action="store_true", help="act with the policy mean, no sampling")
    parser.add_argument("--iteration", type=int, default=None, help="checkpoint to load (default: the newest)")
    parser.add_argument("--render", action="store_true",
                        help="also write an MP4 (and, for brax's tasks, an HTML replay) of one episode per seed")
    parser.add_argument("--compilation_cache", default=Config().compilation_cache,
                        help="folder of JAX's persistent compilation cache ('none': off); your own setting, never one "
                        "read from the run directory")
    args = parser.parse_args(argv)
    if args.episodes < 1 or (args.depth is not None and args.depth < 1):
        print("error: --episodes and --depth must be at least 1.", file=sys.stderr)
        return 2
    try:
        agents = load_agents(args.run_dir, args.iteration)
    except (ConfigError, CheckpointError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    config = agents.config
    compiling.use_compilation_cache(args.compilation_cache)
    trained = 1 if config.algo == "ppo2" else config.depths[0]
    depth = args.depth or trained
    problem = None
    if args.mode == "trajectory" and agents.network.transition is None:
        problem = "--mode trajectory needs a network with a transition model (network ppn)."
    elif args.depth is not None and args.mode == "mpc":
        problem = "--depth has no effect with --mode mpc, which acts on the real state every step."
    elif args.mode == "trajectory" and depth > trained:
        problem = (f"--depth {depth} is not accepted with --mode trajectory; the run trained its policy on predicted "
                   f"states to depth d_pi={trained}.")
    elif depth > config.episode_length:
        problem = f"--depth {depth} is not accepted; it must be at most the episode length, {config.episode_length}."
    elif not os.access(args.run_dir, os.W_OK):
        problem = f"cannot write the evaluation into {args.run_dir}: permission denied or read-only."
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    if args.render and config.task == "toy_balance":
        print("error: --render needs an MJX task; toy_balance has nothing to draw.", file=sys.stderr)
        return 2
    try:
        env = tasks.make_env(config.task)
    except ConfigError as e:
        print(f"error: {e} A run trained on an environment object of its own is evaluated through the Python API, "
              "evaluate_agents(load_agents(run_dir), ..., env=...).", file=sys.stderr)
        return 2
    stats = agents.obs_stats
    report = {"run_dir": args.run_dir,
              **evaluate_agents(agents, args.mode, depth, args.episodes, args.deterministic)}
    name = f"eval_{args.mode}_d{depth}{'_deterministic' if args.deterministic else ''}.json"
    try:
        write_json(os.path.join(args.run_dir, name), report, indent=2)
    except OSError as e:
        print(f"error: could not write the evaluation ({describe_os_error(e)}).", file=sys.stderr)
        return 1
    if args.render:
        def one_episode(k: int, seed: int) -> tuple:  # one seed's arguments of the render program
            pick = lambda tree: jax.tree.map(lambda x: x[k], tree)  # noqa: E731
            return pick(agents.params), pick(stats) if stats is not None else None, agents.obs_clip[k], \
                jax.random.PRNGKey(seed)

        render = jax.jit(lambda p, s, c, k: episode_states(env, agents.network, p, s, k,
                                                           episode_length=config.episode_length, obs_clip=c))
        for k, seed in enumerate(agents.seeds):
            states, length = render(*one_episode(k, seed))
            states = jax.device_get(states)
            stem = os.path.join(args.run_dir, f"episode_seed{seed}")
            if can_render_html(env):
                with open(stem + ".html", "w") as f:
                    f.write(render_html(env, states, int(length)))
                print(f"wrote {stem}.html ({int(length)} steps)", file=sys.stderr)
            try:
                render_mp4(env, states, int(length), stem + ".mp4")
                print(f"wrote {stem}.mp4 ({int(length)} steps)", file=sys.stderr)
            except Exception as e:  # no GL backend or no encoder: the HTML replay still stands
                print(f"no MP4 ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); needs MuJoCo's "
                      "renderer with a GL backend (MUJOCO_GL=egl) and imageio-ffmpeg (pip install "
                      "'ppn_jax[render]').", file=sys.stderr)
    print(json.dumps({k: report[k] for k in ("mode", "depth", "mean_return", "std_return")}))
    return 0


def entry() -> None:
    """The `ppn-evaluate` command (and `python -m ppn_jax.evaluate`)."""
    from ppn_jax.checkpoint import exit_command

    exit_command(main())


if __name__ == "__main__":
    entry()
