"""Where the runs of a program start: fresh agents initialised by the init program, or resumed ones restored from
their newest checkpoints, stacked on one agent axis in the runs' order."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import numpy as np

from ppn_jax import checkpoint, compiling, parallel
from ppn_jax.config import Config, ConfigError
from ppn_jax.program import init_args, init_program
from ppn_jax.trainer import Trainer


def restore(trainer: Trainer, config: Config, run_dir: str, layout: parallel.Plan):
    """(state, iteration) of a run's newest checkpoint, after checking it belongs to this task and size; its arrays
    replicated over the layout's devices (whatever devices it was saved from). The hyperparameters are the config's:
    a resume may extend total_steps, which stretches the schedules."""
    iteration = checkpoint.latest_iteration(run_dir)
    meta = checkpoint.read_meta(run_dir, iteration)
    checkpoint.check_compatible(meta, config, run_dir, trainer.obs_size, trainer.action_size)
    seeds, hparams = init_args([config])
    abstract = jax.eval_shape(init_program(trainer), seeds, hparams)
    state = checkpoint.restore_state(run_dir, iteration, parallel.replicated(layout, abstract))
    return state.replace(hparams=hparams), iteration


def compile_init(trainer: Trainer, args, layout) -> compiling.Compiled:
    """The init program compiled for `args` (`init_args` of fresh runs), its state on every device of the layout."""
    return compiling.compile_program(init_program(trainer), args, out_shardings=parallel.everywhere(layout))


class Start(NamedTuple):
    """Where the runs start: their stacked state (leaves [agents, ...]) and the iteration they share."""

    state: Any
    iteration: int


def start_states(trainer: Trainer, configs: list[Config], resume_dirs: list[str | None], layout) -> Start:
    """The runs' starting state, their agents stacked in the runs' order: resumed runs restored and verified first
    (a refused resume raises before anything compiles), then the fresh runs' init program compiled and run. Writes
    nothing: a damaged checkpoint or a refused resume leaves every directory as it was."""
    restored = {d: restore(trainer, c, d, layout) for c, d in zip(configs, resume_dirs, strict=True) if d}
    for config, resume_dir in zip(configs, resume_dirs, strict=True):
        if resume_dir is not None:
            checkpoint.check_length(config, resume_dir, restored[resume_dir][1])
    saved = {i for _, i in restored.values()} | ({0} if None in resume_dirs else set())
    if len(saved) > 1:
        iterations = ", ".join(f"{d}: {i}" for d, (_, i) in restored.items())
        raise ConfigError(f"runs resumed together must have saved the same iteration ({iterations}); resume "
                          "them apart.")
    fresh = [c for c, r in zip(configs, resume_dirs, strict=True) if r is None]
    if not fresh:
        return Start(parallel.stack_on_host([restored[d][0] for d in resume_dirs]), saved.pop())
    args = init_args(fresh)
    init = compile_init(trainer, args, layout)
    initial = init.call(*args)
    if len(fresh) == len(configs):
        return Start(initial, 0)
    states, first_fresh = [], 0
    for config, resume_dir in zip(configs, resume_dirs, strict=True):
        if resume_dir is None:
            agents = slice(first_fresh, first_fresh + config.seeds)
            states.append(jax.tree.map(lambda x, a=agents: np.asarray(x)[a], initial))
            first_fresh += config.seeds
        else:
            states.append(restored[resume_dir][0])
    return Start(parallel.stack_on_host(states), saved.pop())
