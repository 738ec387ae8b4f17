# The baseline comparison's optional row: PPO2 with OpenAI baselines' network (separate 64x64 tanh actor and
# critic) instead of PPN's, same settings otherwise. Its results join the baseline experiment's tables (same name).
name: baseline
common: {total_steps: 1000000, seeds: 15, eval_episodes: 10, network: baselines}
tasks: [inverted_pendulum, hopper, walker2d, swimmer, halfcheetah, humanoid, ant]
variants:
  - {algo: ppo2}
runs:
  - {task: inverted_double_pendulum, algo: ppo2, seeds: 5}
