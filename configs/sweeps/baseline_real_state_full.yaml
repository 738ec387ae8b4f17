# The baseline comparison's variant row: PPN d=2 with the real state's terms at full weight and the deeper terms
# averaged (depth_weighting: real_state_full), beside the paper's PPN; same settings otherwise. Its results join the
# baseline experiment's tables (same name), where each run is tested against that task's PPO2 and PPN d=2.
# hopper's, walker2d's and halfcheetah's 15 seeds train as three runs of 5 (seeds 0-4, 5-9, 10-14; the analysis
# merges them into one row), so that each part trains in about an hour on a 2-core CPU; on a GPU a task's three
# share one program.
name: baseline
common: {total_steps: 1000000, seeds: 15, eval_episodes: 10, algo: ppn, depth: 2, depth_weighting: real_state_full}
tasks: [inverted_pendulum, swimmer, humanoid, ant]
runs:
  - {task: inverted_double_pendulum, seeds: 5}
  - {task: hopper, seeds: 5}
  - {task: hopper, seeds: 5, seed: 5}
  - {task: hopper, seeds: 5, seed: 10}
  - {task: walker2d, seeds: 5}
  - {task: walker2d, seeds: 5, seed: 5}
  - {task: walker2d, seeds: 5, seed: 10}
  - {task: halfcheetah, seeds: 5}
  - {task: halfcheetah, seeds: 5, seed: 5}
  - {task: halfcheetah, seeds: 5, seed: 10}
