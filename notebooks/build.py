"""Writes the notebooks from the cell sources below, so they stay reviewable as code.

`python notebooks/build.py` writes them without outputs; `--execute` also runs them top to bottom in the smoke
setting (SMOKE=1) on this machine and keeps the outputs, so that they read well where they are shown unexecuted.
"""

import os
import sys

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = os.path.dirname(os.path.abspath(__file__))

INSTALL = '''# Install, unless ppn_jax is importable: from a checkout (this folder's parent, or the folder PPN_JAX_REPO
# names), else (Colab) from PPN_JAX_REPO's git URL (https://..., git@..., file://...). On a GPU a CUDA jax already
# installed (Colab's) is kept where it is in our range; only without one does the cuda12 extra install it.
# MUJOCO_GL=egl before anything imports mujoco: a headless machine draws through EGL.
import importlib.util, os, shutil, subprocess, sys
os.environ.setdefault("MUJOCO_GL", "egl")
if importlib.util.find_spec("ppn_jax") is None:
    cuda_jax = any(importlib.util.find_spec(f"jax_cuda{major}_plugin") for major in (12, 13))
    extras = "analysis,render" + (",cuda12" if shutil.which("nvidia-smi") and not cuda_jax else "")
    repo = os.environ.get("PPN_JAX_REPO") or ".."
    if repo.startswith("git@"):  # scp-like address: pip takes it as ssh://
        repo = "ssh://" + repo.replace(":", "/", 1)
    folder = repo.removeprefix("file://") if "://" not in repo or repo.startswith("file://") else None
    if folder is not None and os.path.exists(os.path.join(folder, "pyproject.toml")):
        target = ["-e", f"{os.path.abspath(folder)}[{extras}]"]
    elif folder is None:
        target = [f"ppn_jax[{extras}] @ {repo if repo.startswith('git+') else 'git+' + repo}"]
    else:
        sys.exit("Set PPN_JAX_REPO to ppn_jax's git URL or to a folder holding its checkout "
                 "(os.environ['PPN_JAX_REPO'] = '...') and run this cell again.")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", *target], check=True)'''

SMOKE = '''# SMOKE=1 shrinks everything to seconds (the toy task); otherwise a few minutes on a Colab GPU (Runtime >
# Change runtime type > GPU).
import os
SMOKE = os.environ.get("SMOKE") == "1"
import jax
print("JAX", jax.__version__, "devices:", jax.devices())'''

quickstart = [
    new_markdown_cell("# ppn_jax quickstart\n\nTrain PPN and PPO2 with a few vmapped seeds, plot their learning "
                      "curves, evaluate, render an episode, and save and reload a checkpoint."),
    new_code_cell(INSTALL),
    new_code_cell(SMOKE),
    new_markdown_cell("## Train\n\nPPO2 is PPN with `alpha_r = 0, d_pi = 1, d_v = 0`: same network, same loop. "
                      "`train_run` is what `python train.py` runs: it writes a run directory with metrics and "
                      "checkpoints."),
    new_code_cell('''import tempfile
from ppn_jax import Config, train_run

task = "toy_balance" if SMOKE else "inverted_pendulum"
sizes = dict(num_envs=16, num_minibatches=4, episode_length=100, total_steps=16 * 32 * 8, iterations_per_chunk=4) \\
    if SMOKE else dict(total_steps=300_000, iterations_per_chunk=10)
runs_dir = tempfile.mkdtemp()
summaries = {}
for algo, extra in [("ppn", {"depth": 2}), ("ppo2", {})]:
    config = Config(task=task, algo=algo, seeds=3, run_dir=runs_dir, run_name=algo,
                    checkpoint_every=0, eval_episodes=5, **sizes, **extra)
    summaries[algo] = train_run(config)
    print(algo, "final return per seed:", summaries[algo]["final_return_by_seed"])'''),
    new_markdown_cell("## Learning curves"),
    new_code_cell('''import matplotlib.pyplot as plt
import numpy as np
from ppn_jax import runlog

fig, ax = plt.subplots(figsize=(6, 3.5))
for algo, summary in summaries.items():
    rows = runlog.read_metrics(os.path.join(summary["run_dir"], "metrics.jsonl"))
    steps = sorted({r["env_steps"] for r in rows})
    curve = np.array([[r["episode_return"] if r["episode_return"] is not None else np.nan
                       for r in rows if r["env_steps"] == s] for s in steps])  # [iterations, seeds]
    mean, std = np.nanmean(curve, axis=1), np.nanstd(curve, axis=1)
    ax.plot(steps, mean, label=algo)
    ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
ax.set_xlabel("env steps"); ax.set_ylabel("episode return"); ax.legend(); plt.show()'''),
    new_markdown_cell("## Evaluate\n\nThe transition ablation's action selection: `mpc` (the policy every step), "
                      "`trajectory` (plan d actions through the learned core module) and `repeat`."),
    new_code_cell('''import functools
import jax.numpy as jnp
from ppn_jax import envs, load_agents, run_episodes, tasks

agents = load_agents(summaries["ppn"]["run_dir"])
env = tasks.make_env(task)
def mean_return(mode, params, stats, log_std, obs_clip, key):
    return run_episodes(env, agents.network, params, stats, log_std, key, mode=mode, depth=2, num_episodes=4,
                        episode_length=agents.config.episode_length, deterministic=True, obs_clip=obs_clip
                        ).returns.mean()

keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(3))
for mode in ("mpc", "trajectory", "repeat"):
    per_seed = jax.vmap(functools.partial(mean_return, mode))(agents.params, agents.obs_stats, agents.log_std,
                                                              agents.obs_clip, keys)
    print(f"{mode:<10} return per seed: {np.round(np.asarray(per_seed), 1)}")'''),
    new_markdown_cell("## Render an episode\n\nAn MP4 through MuJoCo's renderer, and brax's HTML viewer (an MJX "
                      "task; the toy task has nothing to draw)."),
    new_code_cell('''from IPython.display import HTML, Video, display
from ppn_jax.render import episode_states, render_html, render_mp4

if env.backend == "mjx":
    pick = lambda tree: jax.tree.map(lambda x: x[0], tree)
    states, length = jax.jit(lambda: episode_states(env, agents.network, pick(agents.params), pick(agents.obs_stats),
                                                    jax.random.PRNGKey(0),
                                                    episode_length=agents.config.episode_length))()
    states = jax.device_get(states)
    video = os.path.join(runs_dir, "episode.mp4")
    render_mp4(env, states, int(length), video)
    display(Video(video, embed=True, html_attributes="controls loop autoplay muted"))
    display(HTML(render_html(env, states, int(length))))
else:
    print("toy task: nothing to render")'''),
    new_markdown_cell("## Save, reload, resume\n\nEvery run keeps orbax checkpoints of its whole training state. "
                      "`load_policy` gives a jit-able policy with the observation normaliser folded in; "
                      "`train_run(config, resume_dir)` continues a run exactly where it stopped."),
    new_code_cell('''from ppn_jax import load_policy

act = jax.jit(load_policy(summaries["ppn"]["run_dir"], seed=0))
obs = envs.reset(env, jax.random.PRNGKey(1), 4).obs
print("actions:", np.round(np.asarray(act(obs)), 3))

more_iterations = agents.config.iterations_per_chunk
config = agents.config.replace(total_steps=agents.config.total_steps + agents.config.batch_size * more_iterations)
longer = train_run(config, resume_dir=summaries["ppn"]["run_dir"])
print(f"after resuming for {more_iterations} more iterations:", longer["final_return_by_seed"])'''),
]

seed_sweep = [
    new_markdown_cell("# Seeds and a hyperparameter in one program\n\n`make_train(config)` gives pure functions; "
                      "`jax.vmap` over keys trains many seeds at once, and over `HyperParams` (the config's traced "
                      "fields) many settings, in one compiled program."),
    new_code_cell(INSTALL),
    new_code_cell(SMOKE),
    new_code_cell('''import jax.numpy as jnp
import numpy as np
from ppn_jax import Config, hyperparams, make_train

task = "toy_balance" if SMOKE else "inverted_pendulum"
sizes = dict(num_envs=16, num_minibatches=4, episode_length=100, total_steps=16 * 32 * 5, iterations_per_chunk=5) \\
    if SMOKE else dict(total_steps=200_000)
config = Config(task=task, algo="ppn", depth=2, **sizes)
trainer = make_train(config)

learning_rates = np.array([3e-5, 1e-4, 3e-4, 1e-3], np.float32)
seeds = 3
hp = hyperparams(config)
grid = jax.tree.map(lambda x: jnp.broadcast_to(x, (len(learning_rates) * seeds,)), hp)._replace(
    learning_rate=jnp.repeat(learning_rates, seeds))
keys = jax.vmap(jax.random.PRNGKey)(jnp.tile(jnp.arange(seeds), len(learning_rates)))
state, metrics = jax.jit(jax.vmap(trainer.train))(keys, grid)   # 12 agents, one program
print("metrics:", metrics.episode_return.shape, "(agents, iterations)")'''),
    new_code_cell('''import matplotlib.pyplot as plt

final = np.asarray(metrics.episode_return[:, -5:].mean(axis=1)).reshape(len(learning_rates), seeds)
plt.figure(figsize=(5, 3.5))
plt.errorbar(learning_rates, final.mean(axis=1), yerr=final.std(axis=1), marker="o", capsize=3)
plt.xscale("log"); plt.xlabel("learning rate"); plt.ylabel("final return (mean +- std over seeds)")
plt.show()
for lr, row in zip(learning_rates, final, strict=True):
    print(f"lr {lr:.0e}: {np.round(row, 1)}")'''),
]


NOTEBOOKS = {"quickstart.ipynb": quickstart, "seed_sweep.ipynb": seed_sweep}
SAVED_OUTPUTS = ("*The outputs saved below come from a smoke execution on a CPU (`SMOKE=1`: the toy task, "
                 "seconds); on a Colab GPU runtime the same cells train the real setting.*")
METADATA = {"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"},
            "accelerator": "GPU", "colab": {"provenance": [], "gpuType": "T4"}}


def build(name: str):
    cells = [NOTEBOOKS[name][0], new_markdown_cell(SAVED_OUTPUTS), *NOTEBOOKS[name][1:]]
    for i, cell in enumerate(cells):
        cell["id"] = f"cell-{i}"  # stable ids, so a rebuild changes nothing
    return new_notebook(cells=cells, metadata=METADATA)


def write(folder: str = HERE, execute: bool = False) -> None:
    for name in NOTEBOOKS:
        notebook = build(name)
        if execute:
            from nbclient import NotebookClient

            os.environ["SMOKE"] = "1"
            NotebookClient(notebook, timeout=600, kernel_name="python3",
                           resources={"metadata": {"path": HERE}}).execute()
        nbformat.write(notebook, os.path.join(folder, name))


if __name__ == "__main__":
    write(execute="--execute" in sys.argv[1:])
