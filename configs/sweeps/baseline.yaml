# The paper's baseline comparison: PPO2 (PPN with alpha_r=0, d_pi=1, d_v=0), PPN d=1 and d=2, 15 seeds
# (5 for inverted_double_pendulum), 1M steps, grounded clipping.
name: baseline
common: {total_steps: 1000000, seeds: 15, eval_episodes: 10}
tasks: [inverted_pendulum, hopper, walker2d, swimmer, halfcheetah, humanoid, ant]
variants:
  - {algo: ppo2}
  - {algo: ppn, depth: 1}
  - {algo: ppn, depth: 2}
runs:
  - {task: inverted_double_pendulum, algo: ppo2, seeds: 5}
  - {task: inverted_double_pendulum, algo: ppn, depth: 1, seeds: 5}
  - {task: inverted_double_pendulum, algo: ppn, depth: 2, seeds: 5}
