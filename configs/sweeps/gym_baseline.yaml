# The paper's baseline comparison on Gymnasium's own -v4 tasks (pip install 'ppn_jax[gym]'): PPO2, PPN d=1 and
# d=2, 15 seeds (5 for InvertedDoublePendulum), 1M steps. Every task runs as its newton4 variant (the solver
# stopped after 4 iterations): docs/benchmarks.md measures it against the model's own settings and Gymnasium.
name: gym_baseline
common: {total_steps: 1000000, seeds: 15, eval_episodes: 10}
tasks: [gym/InvertedPendulum-v4:newton4, gym/Hopper-v4:newton4, gym/Walker2d-v4:newton4, gym/Swimmer-v4:newton4,
        gym/HalfCheetah-v4:newton4, gym/Humanoid-v4:newton4, gym/Ant-v4:newton4]
variants:
  - {algo: ppo2}
  - {algo: ppn, depth: 1}
  - {algo: ppn, depth: 2}
runs:
  - {task: "gym/InvertedDoublePendulum-v4:newton4", algo: ppo2, seeds: 5}
  - {task: "gym/InvertedDoublePendulum-v4:newton4", algo: ppn, depth: 1, seeds: 5}
  - {task: "gym/InvertedDoublePendulum-v4:newton4", algo: ppn, depth: 2, seeds: 5}
