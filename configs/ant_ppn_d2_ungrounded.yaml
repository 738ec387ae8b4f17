# PPN d = 2 with ungrounded clipping: references from one depth rollout with the old parameters.
task: ant
algo: ppn
depth: 2
clipping: ungrounded
total_steps: 1000000
