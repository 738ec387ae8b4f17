# Clipping ablation: PPN d = 2 with the value and reward heads unclipped (the policy ratio is still clipped).
task: walker2d
algo: ppn
depth: 2
clipping: none
total_steps: 1000000
