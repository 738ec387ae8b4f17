"""MJX's line search stopped once no env's search goes on, against MJX's own loop of fixed length.

MJX runs each solver iteration's line search as a `lax.scan` of the model's `ls_iterations` passes (MuJoCo's
default 50; brax's ant and humanoid set 4) whose body is a `lax.cond` on the search's own stopping test. Vmapped
over the envs, that cond becomes a select: every pass runs for every env, its result kept only while that env's
search goes on. A `lax.while_loop` with the same body and test, vmapped, also keeps each env's carry once its own
test fails, so every env's result stays the same (on a GPU up to float rounding, as XLA compiles the while loop's
body otherwise than the scan's), and it stops after the batch's longest search instead of after all passes; each
pass then waits on its loop's condition.

For each task: raw env steps per second (random actions in [-1, 1], `--num_envs` envs, `--steps` env steps in one
`lax.scan` from reset states; the median of `--rounds` timings of `--calls` calls each, after a warm-up call, the
two sides timed in turn) with MJX's loop and with the early stop, in one process on one device, whether the two
programs differ, and whether their final observations are bitwise equal. Both programs of all tasks compile first,
concurrently. Writes <out>/<card>-line-search.json and prints a table last.

Usage (GPU):  python bench/line_search.py                    # the paper's tasks at the study's 45 x 64 envs
Smoke (CPU):  python bench/line_search.py --tasks hopper --num_envs 4 --steps 2 --calls 1 --rounds 1 --out /tmp/bench
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import json
import os
import sys
import time

import jax
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import report  # noqa: E402
from throughput import card_name, raw_simulator, steady_seconds  # noqa: E402

from ppn_jax import quiet, runlog, tasks  # noqa: E402

with quiet.mjx_import():
    from mujoco.mjx._src import solver

TASKS = ("halfcheetah", "hopper", "walker2d", "swimmer", "humanoid", "ant")
SIDES = ("fixed", "early_stop")  # MJX's loop of ls_iterations passes; the loop that ends with the batch's searches


def while_loop_to_the_last(cond_fun, body_fun, init_val, max_iter):
    """MJX's `_while_loop_scan` (at most `max_iter` passes of `body_fun` while `cond_fun` holds, an env's value
    left alone once its own test fails) as a while loop, which vmapped runs until no env's test holds."""

    def go_on(carry):
        _, holds, passes = carry
        return holds & (passes < max_iter)

    def one_pass(carry):
        value, _, passes = carry
        value = body_fun(value)
        return value, cond_fun(value), passes + 1

    return jax.lax.while_loop(go_on, one_pass, (init_val, cond_fun(init_val), 0))[0]


@contextlib.contextmanager
def line_search(side: str):
    """Trace MJX's line search as `side` says while inside (MJX reads the loop from its module when traced)."""
    fixed = solver._while_loop_scan
    if side == "early_stop":
        solver._while_loop_scan = while_loop_to_the_last
    try:
        yield
    finally:
        solver._while_loop_scan = fixed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--num_envs", type=int, default=45 * 64, help="envs stepped together (the study's program)")
    parser.add_argument("--steps", type=int, default=32, help="env steps per call (one rollout)")
    parser.add_argument("--calls", type=int, default=5, help="calls per timing")
    parser.add_argument("--rounds", type=int, default=3, help="timings per side, taken in turn; the median is kept")
    parser.add_argument("--out", default=os.path.join(ROOT, "bench", "results"))
    args = parser.parse_args()
    lowered = {}
    start = time.time()
    for task in args.tasks:  # traced one by one: the line search is chosen by a module attribute while tracing
        fn, state = raw_simulator(tasks.make_env(task), args.num_envs, args.steps)
        for side in SIDES:
            with line_search(side):
                # a function of its own per side: jit would reuse the first side's trace of `fn` for the second
                lowered[task, side] = (jax.jit(lambda state, fn=fn: fn(state)).lower(state), state)
    with concurrent.futures.ThreadPoolExecutor(len(lowered)) as pool:
        compiled = dict(zip(lowered, pool.map(lambda pair: pair[0].compile(), lowered.values()), strict=True))
    result = {"kind": "line_search", "card": card_name(), "device_kind": jax.devices()[0].device_kind,
              "jax_version": jax.__version__, "versions": runlog.package_versions(), "num_envs": args.num_envs,
              "steps": args.steps, "calls": args.calls, "rounds": args.rounds,
              "command": " ".join(["python bench/line_search.py", *sys.argv[1:]]),
              "compile_wall_s": round(time.time() - start, 2), "tasks": {}}
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"{result['card']}-line-search.json")
    for task in args.tasks:
        state = lowered[task, "fixed"][1]
        row = {"ls_iterations": int(tasks.make_env(task).sys.opt.ls_iterations),
               "programs_differ": lowered[task, "fixed"][0].as_text() != lowered[task, "early_stop"][0].as_text()}
        seconds = {side: [] for side in SIDES}
        for _ in range(args.rounds):  # the sides in turn, so that neither gains from going second
            for side in SIDES:
                seconds[side].append(steady_seconds(compiled[task, side], state, args.calls))
        finals = {side: np.asarray(compiled[task, side](state)) for side in SIDES}
        for side in SIDES:
            row[f"{side}_sps"] = args.num_envs * args.steps / float(np.median(seconds[side]))
        row["bitwise_equal"] = bool(np.array_equal(finals["fixed"], finals["early_stop"]))
        result["tasks"][task] = row
        print(f"{task}: {row}", file=sys.stderr, flush=True)
        with open(path, "w") as f:  # a run cut short keeps the tasks it timed
            json.dump(result, f, indent=2)
    title, table = report.line_search(result)  # the benchmarks page's table of this result
    print("\n".join(["", title, "", *table]))
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
