# A seconds-long sweep on the toy task: the whole pipeline (sweep, results, analysis) on any machine.
name: smoke
common: {total_steps: 20480, seeds: 3, num_envs: 16, num_minibatches: 4, episode_length: 100, eval_episodes: 5}
tasks: [toy_balance]
variants:
  - {algo: ppo2}
  - {algo: ppn, depth: 1}
  - {algo: ppn, depth: 2}
