# Grounded vs ungrounded clipping, PPN d=2 on the eight tasks (the grounded runs are the baseline sweep's).
# The transition ablation too: how well each clipping scheme's learned model plans d=2 actions open-loop.
name: clipping
common: {total_steps: 1000000, seeds: 5, eval_episodes: 10, algo: ppn, depth: 2}
ablation: {modes: [mpc, trajectory, repeat], episodes: 10}
tasks: [inverted_pendulum, inverted_double_pendulum, hopper, walker2d, swimmer, halfcheetah, humanoid, ant]
variants:
  - {clipping: grounded}
  - {clipping: ungrounded}
