# The learning check of `reset_states: per_segment` (an env that ends restarts from a fresh state drawn when the
# segment began) against the default `every_step`: PPO2 and PPN d=2, 5 seeds, 1M steps, on hopper and walker2d,
# whose episodes end most often, and on the two pendulums, whose episodes end often until the pole is balanced.
# The every_step controls are the baseline experiment's runs of the same settings (15 seeds; 5 on
# inverted_double_pendulum), which the report tests against.
name: reset_states
common: {total_steps: 1000000, seeds: 5, eval_episodes: 10, reset_states: per_segment}
tasks: [hopper, walker2d, inverted_pendulum, inverted_double_pendulum]
variants: [{algo: ppo2}, {algo: ppn, depth: 2}]
