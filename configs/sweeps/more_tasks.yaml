# PPO2 and PPN d=2 beyond the paper's tasks: two more of brax's MJX tasks and two of MuJoCo Playground's DM Control
# Suite (pip install 'ppn_jax[playground]'), 5 seeds, 1M steps, the paper's hyperparameters.
name: more_tasks
common: {total_steps: 1000000, seeds: 5}
tasks: [reacher, pusher, playground/CartpoleSwingup, playground/CheetahRun]
variants: [{algo: ppo2}, {algo: ppn, depth: 2}]
