# PPO2 as OpenAI baselines runs it on MuJoCo (the paper's baseline), on the PPN network's encoder and heads
# (PPN with alpha_r = 0, d_pi = 1, d_v = 0). Every other field keeps the paper's default (see README).
task: humanoid
algo: ppo2
total_steps: 1000000
