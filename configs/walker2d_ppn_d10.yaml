# PPN depth study: d = d_pi = d_v = d_r = 10, grounded clipping.
task: walker2d
algo: ppn
depth: 10
clipping: grounded
total_steps: 1000000
