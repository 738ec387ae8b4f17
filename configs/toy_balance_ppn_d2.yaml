# The cheap pure-JAX task of the tests: a smoke run in seconds on any machine.
task: toy_balance
algo: ppn
depth: 2
num_envs: 16
num_minibatches: 4
episode_length: 100
total_steps: 20480
