# Our PPO2 calibrated against the field's: OpenAI baselines' ppo2 configuration for MuJoCo (config.PRESETS
# ['baselines']) on Gymnasium's tasks, 15 seeds, 1M steps, beside baselines' and CleanRL's published figures.
# Every run keeps baselines' 2048-sample batch but steps 64 envs x 32 steps instead of 1 x 2048, a layout the
# GPU steps in minutes (the one-env run at the end tests that it trains alike); every task runs as its newton4
# variant (docs/benchmarks.md). The other runs are the ladder from baselines' configuration towards the paper's
# (one setting changed at a time, 5 seeds) and PPN on the calibrated settings. Runs that differ only in variant
# fields share one compiled program per task and network.
name: calibration
preset: baselines
common: {total_steps: 1000000, seeds: 15, eval_episodes: 10, num_envs: 64, unroll_length: 32}
tasks: [gym/Hopper-v4:newton4, gym/Walker2d-v4:newton4, gym/HalfCheetah-v4:newton4, gym/Swimmer-v4:newton4]
variants:
  - {}                                                               # baselines' configuration
  - {std_mode: schedule, seeds: 5}                                   # the paper's std schedule
  - {regression_loss: huber, seeds: 5}                               # the paper's Huber value loss
  - {network_init: lecun, seeds: 5}                                  # LeCun initialisation
  - {bootstrap_truncation: true, advantage_scope: batch, seeds: 5}   # our GAE at time limits, advantage scale
runs:
  - {task: "gym/InvertedPendulum-v4:newton4"}
  - {task: "gym/InvertedDoublePendulum-v4:newton4"}
  # PPN's network (PPO2 on it, and PPN on the calibrated settings), one more program per task
  - {task: "gym/Hopper-v4:newton4", network: ppn, seeds: 5}
  - {task: "gym/Hopper-v4:newton4", network: ppn, algo: ppn, depth: 1}
  - {task: "gym/Hopper-v4:newton4", network: ppn, algo: ppn, depth: 2}
  - {task: "gym/Walker2d-v4:newton4", network: ppn, seeds: 5}
  - {task: "gym/Walker2d-v4:newton4", network: ppn, algo: ppn, depth: 1}
  - {task: "gym/Walker2d-v4:newton4", network: ppn, algo: ppn, depth: 2}
  - {task: "gym/HalfCheetah-v4:newton4", network: ppn, seeds: 5}
  - {task: "gym/HalfCheetah-v4:newton4", network: ppn, algo: ppn, depth: 1}
  - {task: "gym/HalfCheetah-v4:newton4", network: ppn, algo: ppn, depth: 2}
  - {task: "gym/Swimmer-v4:newton4", network: ppn, seeds: 5}
  - {task: "gym/Swimmer-v4:newton4", network: ppn, algo: ppn, depth: 1}
  - {task: "gym/Swimmer-v4:newton4", network: ppn, algo: ppn, depth: 2}
  # Gymnasium's own solver settings against newton4, on the task that misses baselines' figure
  - {task: "gym/Swimmer-v4", seeds: 5}
  # baselines' own one-env layout, and one between it and 64 x 32 with the same 2048 samples per iteration
  - {task: "gym/Hopper-v4:newton4", num_envs: 1, unroll_length: 2048, seeds: 5}
  - {task: "gym/Hopper-v4:newton4", num_envs: 1, unroll_length: 2048, seeds: 10, seed: 5}
  - {task: "gym/Swimmer-v4:newton4", num_envs: 8, unroll_length: 256, seeds: 3}
  - {task: "gym/Swimmer-v4:newton4", num_envs: 8, unroll_length: 256, seeds: 2, seed: 3}
  - {task: "gym/Swimmer-v4:newton4", num_envs: 8, unroll_length: 256, seeds: 10, seed: 5}
