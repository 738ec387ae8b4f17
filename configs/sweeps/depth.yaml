# Depth study on walker2d and ant: d in {1, 2, 5, 10}, 5 seeds; the four depths of a task share one program.
# The transition ablation: every finished run's final policies are evaluated with mpc, trajectory and repeat
# action selection (plan length d), 10 episodes per seed.
name: depth
common: {total_steps: 1000000, seeds: 5, eval_episodes: 10, algo: ppn}
ablation: {modes: [mpc, trajectory, repeat], episodes: 10}
tasks: [walker2d, ant]
variants:
  - {depth: 1}
  - {depth: 2}
  - {depth: 5}
  - {depth: 10}
