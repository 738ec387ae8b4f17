# Clipping ablation on walker2d and ant: all heads clipped vs value and reward heads unclipped (PPN d=2, 5 seeds).
name: heads
common: {total_steps: 1000000, seeds: 5, eval_episodes: 10, algo: ppn, depth: 2}
tasks: [walker2d, ant]
variants:
  - {clipping: grounded}
  - {clipping: none}
