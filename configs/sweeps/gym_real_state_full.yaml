# The Gymnasium baseline comparison's variant row: PPN d=2 with the real state's terms at full weight and the
# deeper terms averaged (depth_weighting: real_state_full), the best PPN variant of the baseline experiment, on
# Gymnasium's own -v4 tasks; same settings as gym_baseline otherwise. Its results join that experiment's tables
# (same name), where each run is tested against that task's PPO2 and PPN d=2. Hopper's, walker2d's and
# halfcheetah's 15 seeds train as three runs of 5 (seeds 0-4, 5-9, 10-14; the analysis merges them into one row),
# so that a part trains on a 2-core CPU in about an hour; on a GPU a task's three share one program.
name: gym_baseline
common: {total_steps: 1000000, seeds: 15, eval_episodes: 10, algo: ppn, depth: 2, depth_weighting: real_state_full}
tasks: [gym/InvertedPendulum-v4:newton4, gym/Swimmer-v4:newton4, gym/Humanoid-v4:newton4, gym/Ant-v4:newton4]
runs:
  - {task: "gym/InvertedDoublePendulum-v4:newton4", seeds: 5}
  - {task: "gym/Hopper-v4:newton4", seeds: 5}
  - {task: "gym/Hopper-v4:newton4", seeds: 5, seed: 5}
  - {task: "gym/Hopper-v4:newton4", seeds: 5, seed: 10}
  - {task: "gym/Walker2d-v4:newton4", seeds: 5}
  - {task: "gym/Walker2d-v4:newton4", seeds: 5, seed: 5}
  - {task: "gym/Walker2d-v4:newton4", seeds: 5, seed: 10}
  - {task: "gym/HalfCheetah-v4:newton4", seeds: 5}
  - {task: "gym/HalfCheetah-v4:newton4", seeds: 5, seed: 5}
  - {task: "gym/HalfCheetah-v4:newton4", seeds: 5, seed: 10}
