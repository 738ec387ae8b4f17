# PPO2 and PPN d=2 beyond the paper's tasks: two more of brax's MJX tasks and MuJoCo Playground's DM Control Suite
# (pip install 'ppn_jax[playground]'), 5 seeds, 1M steps, the paper's hyperparameters.
# CheetahRun's reset runs 200 physics steps to let the cheetah settle, so a fresh state for every env at every step
# (reset_states: every_step) would cost 200 simulator steps per env step; its runs make fresh states once per
# segment instead. Its episodes end only at the 1000-step time limit, never within one 32-step segment, so that
# draws the same restarts.
name: more_tasks
common: {total_steps: 1000000, seeds: 5}
tasks: [reacher, pusher, playground/CartpoleSwingup, playground/PointMass]
variants: [{algo: ppo2}, {algo: ppn, depth: 2}]
runs:
  - {task: playground/CheetahRun, algo: ppo2, reset_states: per_segment}
  - {task: playground/CheetahRun, algo: ppn, depth: 2, reset_states: per_segment}
