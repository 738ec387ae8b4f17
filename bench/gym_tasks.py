"""Gymnasium's MuJoCo tasks on MJX (`gym/...`), their cheaper variants, and brax's MJX ports of the same tasks.

--measure speed: env steps per second of every task, every variant and brax's port, in one process on one card:
  random actions in [-1, 1] for `--num_envs` envs, each env step the task's full frame skip, `--steps` steps in one
  `lax.scan`, timed after a warm-up call. All programs compile first, concurrently. Writes
  <out>/<card>-gym-speed[-<tag>].json, with XLA_FLAGS recorded.
--measure agreement (needs gymnasium): for every task and variant, against Gymnasium's own CPU environment,
  * re-synced: the largest relative observation error and reward error over `--steps` steps, each step started
    from Gymnasium's state (as tests/test_gym_tasks.py checks), and how many steps disagree on termination;
  * free-running: from one reset state and one action sequence, the first step at which the two trajectories'
    observations part by more than 1% of the observation's scale (none: they agree until either episode ends or
    `--free_steps`).
  Writes <out>/gym-agreement.json (MJX in float32 on the default device, MuJoCo in float64).
--measure model_changes: where MJX and MuJoCo part on a task's model (Ant-v4 by default), both in float64: along
  one MuJoCo trajectory of `--steps` physics steps under random controls (restarted where the body falls), each
  step also taken by MJX from MuJoCo's state; the share of steps whose velocities differ by more than 1e-3 of
  their scale, on steps with contacts and without, for the model as it is and with one change made to both
  simulators (joint limits off, Euler for RK4, contact margins zero, joint limits off and Euler). Writes
  <out>/gym-model-changes.json.
Usage (GPU):  python bench/gym_tasks.py --measure speed
Usage (CPU):  python bench/gym_tasks.py --measure agreement
              python bench/gym_tasks.py --measure model_changes --tasks Ant-v4 --steps 300
Smoke:        python bench/gym_tasks.py --measure speed --tasks InvertedPendulum-v4 --num_envs 4 --steps 2 --out /tmp/b
"""

from __future__ import annotations

import argparse
import concurrent.futures
import functools
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from throughput import card_name, compile_variant, given_xla_flags, raw_simulator, steady_seconds  # noqa: E402

from ppn_jax import gym_tasks, runlog, tasks  # noqa: E402

# brax's MJX port of each task (swimmer: brax's model, stepped on MJX by ppn_jax)
BRAX_PORT = {"Hopper-v4": "hopper", "Walker2d-v4": "walker2d", "HalfCheetah-v4": "halfcheetah", "Ant-v4": "ant",
             "Humanoid-v4": "humanoid", "Swimmer-v4": "swimmer", "InvertedPendulum-v4": "inverted_pendulum",
             "InvertedDoublePendulum-v4": "inverted_double_pendulum"}
FAITHFUL = "faithful"  # the row of a task's own options
PART = 1e-2  # free-running trajectories part where the observation error exceeds this share of its scale


def task_env(name: str, variant: str):
    return gym_tasks.GymTask(name, None if variant == FAITHFUL else variant)


def measure_speed(names, variants, args, path: str) -> dict:
    """Compile every program, then time each in turn, writing `path` after each (a run cut short keeps what it
    measured)."""
    builds = {}
    for name in names:
        for variant in variants:
            builds[f"{name}:{variant}"] = functools.partial(raw_simulator, task_env(name, variant), args.num_envs,
                                                            args.steps)
        builds[f"{name}:brax"] = functools.partial(raw_simulator, tasks.make_env(BRAX_PORT[name]), args.num_envs,
                                                   args.steps)
    start = time.time()
    with concurrent.futures.ThreadPoolExecutor(len(builds)) as pool:
        compiled = dict(zip(builds, pool.map(compile_variant, builds.values()), strict=True))
    result = {"kind": "gym_speed", "card": card_name(), "device_kind": jax.devices()[0].device_kind,
              "jax_version": jax.__version__, "versions": runlog.package_versions(), "xla_flags": given_xla_flags(),
              "num_envs": args.num_envs, "steps": args.steps, "calls": args.calls,
              "compile_wall_s": time.time() - start, "sps": {}, "compile_s": {}}
    for key, (fn, arg, compile_s) in compiled.items():
        result["sps"][key] = args.num_envs * args.steps / steady_seconds(fn, arg, args.calls)
        result["compile_s"][key] = compile_s
        print(f"{key}: {result['sps'][key]:.0f} env steps/s", file=sys.stderr, flush=True)
        with open(path, "w") as f:
            json.dump(result, f, indent=2)
    return result


def agreement(name: str, variant: str, steps: int, free_steps: int) -> dict:
    import gymnasium as gym

    ours, ref = task_env(name, variant), gym.make(name).unwrapped

    state_at, step = jax.jit(ours.state), jax.jit(ours.step)

    def gymnasium_state():
        return state_at(jnp.asarray(ref.data.qpos, jnp.float32), jnp.asarray(ref.data.qvel, jnp.float32))

    def compare(after, obs, reward):
        return (float(np.abs(np.asarray(after.obs) - obs).max() / (1.0 + np.abs(obs).max())),
                abs(float(after.reward) - reward) / (1.0 + abs(reward)))

    rng = np.random.default_rng(0)
    ref.reset(seed=0)
    obs_error = reward_error = 0.0
    termination_mismatches = 0
    for k in range(steps):
        action = rng.uniform(-1.0, 1.0, ours.action_size).astype(np.float32)
        after = step(gymnasium_state(), action)
        obs, reward, terminated, _, _ = ref.step(np.asarray(ours.control(jnp.asarray(action)), np.float64))
        errors = compare(after, obs, reward)
        obs_error, reward_error = max(obs_error, errors[0]), max(reward_error, errors[1])
        termination_mismatches += bool(after.done) != terminated
        if terminated:
            ref.reset(seed=k + 1)

    ref.reset(seed=0)
    state = gymnasium_state()
    parted, ended = None, free_steps
    for k in range(free_steps):
        action = rng.uniform(-1.0, 1.0, ours.action_size).astype(np.float32)
        state = step(state, action)
        obs, reward, terminated, _, _ = ref.step(np.asarray(ours.control(jnp.asarray(action)), np.float64))
        if compare(state, obs, reward)[0] > PART:
            parted = k + 1
            break
        if terminated or bool(state.done):
            ended = k + 1
            break
    return {"obs_error": obs_error, "reward_error": reward_error, "termination_mismatches": termination_mismatches,
            "steps": steps, "free_parted_at": parted, "free_steps": ended if parted is None else None}


MODEL_CHANGES = {
    "as it is": {},
    "joint limits off": {"limits": False},
    "Euler in place of RK4": {"euler": True},
    "contact margins 0": {"margin": 0.0},
    "joint limits off, Euler": {"limits": False, "euler": True},
}
APART = 1e-3  # a step whose velocity error exceeds this share of the velocities' scale counts as parted


def _restart(model, data, rng) -> None:
    """A fresh state near the model's initial one, as Gymnasium's reset noise gives."""
    import mujoco

    mujoco.mj_resetData(model, data)
    data.qpos[:] = model.qpos0 + rng.uniform(-0.1, 0.1, model.nq)
    data.qvel[:] = 0.1 * rng.standard_normal(model.nv)


def model_changes(name: str, steps: int) -> dict:
    """Per model change: the share of physics steps on which MJX (float64) and MuJoCo part, overall and on steps
    with and without contacts (`--measure model_changes`)."""
    import copy

    import mujoco
    from mujoco import mjx

    jax.config.update("jax_enable_x64", True)  # float32 rounding apart: what remains is the model's treatment
    base = mujoco.MjModel.from_xml_path(gym_tasks.model_path(gym_tasks.SPECS[name].xml))
    rows = {}
    for label, change in MODEL_CHANGES.items():
        model = copy.deepcopy(base)
        if change.get("limits") is False:
            model.jnt_limited[:] = 0
        if change.get("euler"):
            model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        if "margin" in change:
            model.geom_margin[:] = change["margin"]
        mjx_step = jax.jit(functools.partial(mjx.step, mjx.put_model(model)))
        rng = np.random.default_rng(0)
        data = mujoco.MjData(model)
        _restart(model, data, rng)
        errors, contacts = [], []
        for _ in range(steps):
            data.ctrl[:] = rng.uniform(-1.0, 1.0, model.nu)
            theirs = mjx_step(mjx.put_data(model, data))
            mujoco.mj_step(model, data)
            errors.append(float(np.abs(np.asarray(theirs.qvel) - data.qvel).max() / (1.0 + np.abs(data.qvel).max())))
            contacts.append(data.ncon > 0)
            floating = model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
            if floating and not 0.3 < data.qpos[2] < 1.0:  # a free body fallen or thrown: start again
                _restart(model, data, rng)
        errors, contacts = np.asarray(errors), np.asarray(contacts)
        rows[label] = {"parted": float(np.mean(errors > APART)), "max_error": float(errors.max()),
                       "with_contacts": float(np.mean(errors[contacts] > APART)) if contacts.any() else None,
                       "without_contacts": float(np.mean(errors[~contacts] > APART)) if (~contacts).any() else None,
                       "contact_steps": int(contacts.sum())}
        print(f"{name} {label}: {rows[label]}", file=sys.stderr, flush=True)
    return {"kind": "gym_model_changes", "task": name, "device_kind": jax.devices()[0].device_kind,
            "jax_version": jax.__version__, "versions": runlog.package_versions(), "steps": steps, "apart": APART,
            "changes": rows}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--measure", choices=("speed", "agreement", "model_changes"), required=True)
    parser.add_argument("--tasks", nargs="+", default=list(gym_tasks.NAMES))
    parser.add_argument("--variants", nargs="+", default=[FAITHFUL, *gym_tasks.VARIANTS])
    parser.add_argument("--num_envs", type=int, default=960, help="speed: envs stepped together (15 seeds x 64)")
    parser.add_argument("--steps", type=int, default=50,
                        help="speed: env steps per timed call; agreement: re-synced steps")
    parser.add_argument("--calls", type=int, default=2, help="speed: timed calls per program")
    parser.add_argument("--tag", default="", help="speed: a name for the result file (for example an XLA flag)")
    parser.add_argument("--free_steps", type=int, default=200, help="agreement: longest free-running comparison")
    parser.add_argument("--out", default=os.path.join(ROOT, "bench", "results"))
    args = parser.parse_args()
    unknown = [v for v in args.variants if v != FAITHFUL and v not in gym_tasks.VARIANTS]
    if unknown or any(name not in gym_tasks.SPECS for name in args.tasks):
        parser.error(f"tasks are among {', '.join(gym_tasks.NAMES)}; variants among {FAITHFUL}, "
                     f"{', '.join(gym_tasks.VARIANTS)}")
    os.makedirs(args.out, exist_ok=True)
    if args.measure == "model_changes":
        result = model_changes(args.tasks[0] if args.tasks != list(gym_tasks.NAMES) else "Ant-v4", args.steps)
        path = os.path.join(args.out, "gym-model-changes.json")
        with open(path, "w") as f:
            json.dump(result, f, indent=2)
        print(f"wrote {path}")
        for label, row in result["changes"].items():
            print(f"{label:<28} parted {row['parted']:.3f}  with contacts {row['with_contacts']}  without "
                  f"{row['without_contacts']}  max {row['max_error']:.1e}")
        return 0
    if args.measure == "speed":
        path = os.path.join(args.out, f"{card_name()}-gym-speed{f'-{args.tag}' if args.tag else ''}.json")
        result = measure_speed(args.tasks, args.variants, args, path)
    else:
        result = {"kind": "gym_agreement", "device_kind": jax.devices()[0].device_kind,
                  "jax_version": jax.__version__, "versions": runlog.package_versions(), "part": PART, "agreement": {}}
        for name in args.tasks:
            for variant in args.variants:
                row = agreement(name, variant, args.steps, args.free_steps)
                result["agreement"][f"{name}:{variant}"] = row
                print(f"{name}:{variant}: {row}", file=sys.stderr, flush=True)
        path = os.path.join(args.out, "gym-agreement.json")
    with open(path, "w") as f:
        json.dump(result, f, indent=2)

    print(f"\n{result['device_kind']}, jax {jax.__version__}: wrote {path}")
    if args.measure == "speed":
        print(f"{'task':<27} " + " ".join(f"{v:>14}" for v in [*args.variants, "brax port"]))
        for name in args.tasks:
            cells = [result["sps"][f"{name}:{v}"] for v in [*args.variants, "brax"]]
            print(f"{name:<27} " + " ".join(f"{c:14.0f}" for c in cells))
    else:
        print(f"{'task:variant':<42} {'obs err':>9} {'reward err':>10} {'done diff':>9} {'parted at':>9}")
        for key, row in result["agreement"].items():
            parted = row["free_parted_at"] or f">{row['free_steps']}"
            print(f"{key:<42} {row['obs_error']:9.1e} {row['reward_error']:10.1e} "
                  f"{row['termination_mismatches']:9d} {parted:>9}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
