# A first check: PPO2 and PPN d=2, 5 seeds, 1M steps, on inverted_pendulum and hopper. Each task's two runs
# train side by side in one compiled program.
name: ppn_check
common: {total_steps: 1000000, seeds: 5, eval_episodes: 0}
tasks: [hopper, inverted_pendulum]
variants:
  - {algo: ppo2}
  - {algo: ppn, depth: 2}
