# PPN with depth d = d_pi = d_v = d_r = 1, grounded clipping (the paper's baseline comparison).
task: swimmer
algo: ppn
depth: 1
clipping: grounded
total_steps: 1000000
