# Depth study on walker2d and ant: d in {1, 2, 5, 10}, 5 seeds. The transition ablation evaluates these runs with
# `python -m ppn_jax.evaluate RUN_DIR --mode trajectory|repeat --depth d`.
name: depth
common: {total_steps: 1000000, seeds: 5, eval_episodes: 10, algo: ppn}
tasks: [walker2d, ant]
variants:
  - {depth: 1}
  - {depth: 2}
  - {depth: 5}
  - {depth: 10}
