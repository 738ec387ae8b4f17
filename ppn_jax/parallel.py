"""Spreading a program over devices with `jax.sharding`: the agent (seed) axis, or each agent's env axis.

The stacked training state has leaves [agents, ...]; its env states and running returns [agents, E, ...].

- ``seeds``: agents are split across devices. Agents are independent, so no device talks to another; each device
  runs the agents it holds, and every agent's result is the one-device result.
- ``envs``: every agent's E environments are split across devices, everything else is replicated. The rollout and
  GAE run locally; XLA inserts the all-reduces (advantage statistics, gradients) and the exchange of samples that
  the minibatch shuffle needs, so the update is the one-device update up to the order of float sums.
- ``auto`` (default): ``seeds`` over the largest number of devices that divides the agent count; ``none``: one device.

Both are the same jitted program with sharding annotations on its input and output (GSPMD), on every device that
`jax.devices()` lists: the local ones, or after `jax.distributed.initialize()` those of every host.
"""

from __future__ import annotations

import glob
import shutil
from typing import Any, NamedTuple

import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ppn_jax import compiling
from ppn_jax.config import Config, ConfigError

AXIS = "devices"


class Plan(NamedTuple):
    """How one program is laid out: `mode` ('seeds', 'envs' or 'none') over `mesh`."""

    mode: str
    mesh: Mesh

    @property
    def num_devices(self) -> int:
        return self.mesh.devices.size

    def describe(self) -> str:
        kind = self.mesh.devices.flat[0].device_kind
        if self.mode == "none":
            return f"one device ({kind})"
        return f"{self.mode} axis split over {self.num_devices} devices ({kind})"


def gpu_unused() -> str | None:
    """A one-line hint where an NVIDIA GPU is visible (nvidia-smi, /dev/nvidia*) but JAX runs on the CPU, as with a
    CPU-only jaxlib; None otherwise."""
    if jax.default_backend() != "cpu":
        return None
    if shutil.which("nvidia-smi") is None and not glob.glob("/dev/nvidia[0-9]*"):
        return None
    return ("an NVIDIA GPU is visible but JAX runs on the CPU; install JAX's CUDA wheels with "
            "pip install -e '.[cuda12]' (NVIDIA driver >= 525) or '.[cuda13]' (driver >= 580).")


def plan(config: Config, num_agents: int) -> Plan:
    """The layout for `num_agents` stacked agents of `config`; ConfigError when the split cannot be even."""
    available = jax.devices()
    wanted = config.num_devices or len(available)
    if wanted > len(available):
        raise ConfigError(f"num_devices={config.num_devices} is not accepted; jax.devices() lists only "
                          f"{len(available)}.")
    mode = config.parallel
    if mode == "auto":
        wanted = max(n for n in range(1, wanted + 1) if num_agents % n == 0)
        mode = "seeds"
    if mode == "none":
        wanted = 1
    if mode == "seeds" and num_agents % wanted:
        raise ConfigError(f"parallel='seeds' with num_devices={wanted} is not accepted; the {num_agents} agents "
                          "(seeds of every run in the program) must split evenly across the devices.")
    if mode == "envs" and config.num_envs % wanted:
        raise ConfigError(f"parallel='envs' with num_devices={wanted} is not accepted; num_envs={config.num_envs} "
                          "must split evenly across the devices.")
    if wanted == 1:
        mode = "none"
    return Plan(mode, Mesh(np.array(available[:wanted]), (AXIS,)))


def state_shardings(layout: Plan, state) -> Any:
    """A NamedSharding for every leaf of a stacked TrainState (or its abstract shape)."""

    def spec(*axes):
        return NamedSharding(layout.mesh, PartitionSpec(*axes))

    if layout.mode == "seeds":
        return jax.tree.map(lambda _: spec(AXIS), state)
    replicated = jax.tree.map(lambda _: spec(), state)
    if layout.mode == "none":
        return replicated
    per_env = jax.tree.map(lambda x: spec(None, AXIS) if x.ndim >= 2 else spec(), state.rollout.env_state)
    return replicated.replace(rollout=replicated.rollout._replace(
        env_state=per_env, discounted_return=spec(None, AXIS)))


def everywhere(layout: Plan) -> NamedSharding:
    """The whole array on every device of the plan (the layout of a freshly made or restored state)."""
    return NamedSharding(layout.mesh, PartitionSpec())


def replicated(layout: Plan, abstract_state):
    """Shape-dtype structs of `abstract_state` replicated on the plan's devices, for restoring a checkpoint saved
    from any number of devices."""
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=everywhere(layout)),
                        abstract_state)


def abstract_placed(layout: Plan, abstract_state):
    """ShapeDtypeStructs of `abstract_state` laid out as `place` lays out the state, to compile for before it
    exists."""
    return jax.tree.map(lambda x, s: jax.ShapeDtypeStruct(x.shape, x.dtype, weak_type=x.weak_type, sharding=s),
                        abstract_state, state_shardings(layout, abstract_state))


def place(layout: Plan, state):
    """The state laid out over the plan's devices."""
    return jax.device_put(state, state_shardings(layout, state))


def compile_chunk(layout: Plan, chunk_fn, state) -> compiling.Compiled:
    """`chunk_fn` (stacked state -> (state, metrics)) jitted for the plan, donating its input, compiled for
    `state`."""
    shardings = state_shardings(layout, state)

    def laid_out(s):
        new_state, metrics = chunk_fn(s)
        return jax.lax.with_sharding_constraint(new_state, shardings), metrics

    return compiling.compile_program(laid_out, (state,), in_shardings=(shardings,), donate=True)


def to_host(tree):
    """NumPy copies of a (possibly multi-host) tree: every process gets all of it."""
    if jax.process_count() == 1:
        return jax.device_get(tree)
    return multihost_utils.process_allgather(tree, tiled=True)


def stack_on_host(trees):
    """The trees' leaves joined on their agent axis, through host memory: joining device arrays op by op would
    compile a small program per leaf shape (a hundred or more for an MJX state)."""
    return trees[0] if len(trees) == 1 else jax.tree.map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]),
                                                         *trees)


def held_here(x) -> bool:
    """Whether this process holds all of `x` (numpy, or a jax array on this process's devices only)."""
    return getattr(x, "is_fully_addressable", True)


def on_host(tree):
    """The tree's leaves that this process holds whole, as numpy (one copy, for several runs to slice); leaves
    spread over processes stay as they are."""
    return jax.tree.map(lambda x: np.asarray(x) if held_here(x) else x, tree)


def stacked_shape(tree, num_agents: int):
    """ShapeDtypeStructs of a stacked state (leaves [agents, ...]) with `num_agents` agents."""
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct((num_agents,) + tuple(x.shape[1:]), x.dtype,
                                                       weak_type=getattr(x, "weak_type", False)), tree)
