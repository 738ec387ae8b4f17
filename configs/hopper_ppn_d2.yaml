# PPN with depth d = d_pi = d_v = d_r = 2, grounded clipping (the paper's baseline comparison).
task: hopper
algo: ppn
depth: 2
clipping: grounded
total_steps: 1000000
