# Why PPN trails PPO2 on hopper: ablations of PPN's objective, 5 seeds, 1M steps, PPO2 and PPN d=2 as controls.
# Runs that differ only in variant and traced fields share one compiled program; the squared-loss and
# projection-off runs change static fields and train in two more programs. The runs with `seed: 5` train seeds 5-9
# of the same variants, so that differences within the noise of 5 seeds are tested on 10 (the analysis merges each
# into its run's row).
name: hopper_gap
common: {task: hopper, total_steps: 1000000, seeds: 5}
runs:
  - {algo: ppo2}
  - {algo: ppn, depth: 2}
  - {algo: ppn, d_pi: 1, d_v: 0, d_r: 1}                  # PPN with PPO2's value loss
  - {algo: ppn, depth: 1, alpha_v: 1.0}                   # the real state's value term at PPO2's weight
  - {algo: ppn, d_pi: 1, d_v: 2, d_r: 2}                  # no policy term at depth 1
  - {algo: ppn, depth: 2, depth_weighting: real_state_full}
  - {algo: ppn, depth: 2, encoder_model_gradients: false}
  - {algo: ppn, depth: 2, alpha_r: 10}
  - {algo: ppn, depth: 2, alpha_r: 100}
  - {algo: ppn, depth: 2, reward_target: standardized}
  - {algo: ppo2, regression_loss: squared}
  - {algo: ppn, depth: 2, regression_loss: squared}
  - {algo: ppo2, project_states: false}
  - {algo: ppn, depth: 2, project_states: false}
  # seeds 5-9
  - {algo: ppo2, seed: 5}
  - {algo: ppn, depth: 2, seed: 5}
  - {algo: ppn, d_pi: 1, d_v: 0, d_r: 1, seed: 5}
  - {algo: ppn, depth: 1, alpha_v: 1.0, seed: 5}
  - {algo: ppn, d_pi: 1, d_v: 2, d_r: 2, seed: 5}
  - {algo: ppn, depth: 2, depth_weighting: real_state_full, seed: 5}
  - {algo: ppn, depth: 2, encoder_model_gradients: false, seed: 5}
  - {algo: ppn, depth: 2, alpha_r: 10, seed: 5}
  - {algo: ppn, depth: 2, alpha_r: 100, seed: 5}
  - {algo: ppn, depth: 2, reward_target: standardized, seed: 5}
  - {algo: ppo2, regression_loss: squared, seed: 5}
  - {algo: ppn, depth: 2, regression_loss: squared, seed: 5}
  - {algo: ppo2, project_states: false, seed: 5}
  - {algo: ppn, depth: 2, project_states: false, seed: 5}
