# The words of docs/results.md; `python results/report.py` adds every number from the results.
intro: |
  Each run trains its seeds vmapped in one compiled program, 1M env steps per seed (1,003,520: whole chunks of
  iterations), with the paper's settings (OpenAI baselines' PPO2 for MuJoCo; PPN's network; the std schedule from
  0.5 to 0.2). A seed's *training return* is the mean raw return of the episodes that ended in its last 10
  iterations; its *evaluation return* is the mean of 10 deterministic episodes of its final policy. Tables give the
  mean +- std over seeds (ddof 0); p-values are two-sided Welch's t-tests of the seeds' training returns. The tasks
  are brax's MJX ports of the paper's Gym MuJoCo tasks (swimmer written on MJX from brax's model), which differ from
  Gym's -v2 tasks in reward terms, contacts, termination and observations: compare PPN with PPO2 within our
  columns, not our numbers with the paper's.

paper: |
  The paper's PPN (grounded clipping, Gym -v2 tasks) beside our baseline comparison, 15 seeds (5 on
  inverted_double_pendulum):
paper_after: |
  PPN is ahead of PPO2 significantly on ant (d=2) and swimmer (d=1), level on halfcheetah, humanoid (d=2) and
  inverted_pendulum (all at its cap), behind in mean within noise on walker2d and inverted_double_pendulum, and
  behind significantly on hopper, at both depths, and on humanoid at d=1. The [hopper page](results/hopper_gap.md)
  finds what explains the hopper gap: the real state's weight in PPN's per-depth averages, and the value loss (with
  baselines' squared value loss, which the paper's PPO2 most likely kept, PPN d=2 is ahead of PPO2 on hopper, as
  in the paper, at 10 seeds at the edge of significance). With the real state's terms at full weight (the
  baseline page's variant row), PPN d=2 is behind PPO2 significantly on none of the eight tasks, and ahead
  significantly on ant and swimmer and at the edge of significance on humanoid.
gym_paper: |
  The same comparison on Gymnasium's own -v4 tasks, the successors of the paper's -v2 tasks (same models,
  observations, rewards and termination; `gym/` tasks in the guide), beside the paper's PPN and OpenAI
  baselines' published PPO2 at 1M steps. Each task runs as its `:newton4` variant (the solver stopped after 4
  iterations, as in brax's ports), which agrees with Gymnasium step by step as closely as the model's own
  settings do on every task but walker2d (docs/benchmarks.md).
gym_paper_after: |
  At the paper's settings PPN is level with PPO2 on every Gymnasium task but halfcheetah, where PPO2 is ahead of
  PPN d=2. Inverted_pendulum is at its cap for nearly every seed of all three and cannot separate them. On
  inverted_double_pendulum, ant and humanoid all three end above the paper's PPN (PPN d=2 ahead of PPO2 on
  humanoid at the edge of significance). On swimmer, hopper and walker2d all three end below both published
  columns, though swimmer and hopper agree with Gymnasium's own step by step (walker2d less closely,
  docs/benchmarks.md): the shortfall lies in the training settings, which the calibration below takes apart.
calibration: |
  Our PPO2 in OpenAI baselines' own configuration for MuJoCo (`preset: baselines`, `config.PRESETS`: separate
  64x64 tanh actor and critic with orthogonal initialisation, a learned log-std starting at 0, squared clipped
  value loss, advantages standardised per minibatch, time limits treated as terminations; 2048 samples per
  iteration in 32 minibatches, 10 epochs, Adam at 3e-4 annealed, clip 0.2, gamma 0.99, lambda 0.95, global-norm
  clip 0.5, observation and reward normalisation clipped at 10) on Gymnasium's tasks, 15 seeds, 1M steps, beside
  baselines' published PPO2 (its MuJoCo benchmark, Gym -v2) and CleanRL's published `ppo_continuous_action`
  (Gymnasium -v4). Each run steps 64 envs x 32 steps per iteration, baselines' batch in a layout the GPU steps
  in minutes, and each task its `:newton4` variant. What still differs
  from baselines: observation and reward statistics are updated once per iteration (baselines' VecNormalize
  updates them at every step), Adam adds its epsilon after the bias correction (optax's and PyTorch's
  placement), the simulator runs in float32 on MJX with the solver stopped after 4 iterations, and the tasks
  are Gymnasium's -v4 where baselines ran Gym's -v2 (the same models; the bindings differ).
calibration_after: |
  On hopper, walker2d, halfcheetah and inverted_double_pendulum, baselines' published PPO2 lies within one std of
  our mean: our PPO2 reproduces the field's once it is configured as the field configures it. CleanRL's figures
  lie within our spread on hopper and walker2d and just below it on halfcheetah, where CleanRL's own seeds are
  the tightest of the three columns. On inverted_pendulum ours ends above baselines' figure and level with
  CleanRL's: most seeds end at or near the episode's cap of 1000, and every seed's deterministic evaluation
  reaches it. Swimmer misses baselines' figure, on Gymnasium's own solver
  settings as on newton4 (the ladder's solver row is level), so the solver is not the cause. CleanRL's own
  script, run by us on Gymnasium's CPU swimmer in float64 (its own page, 3 seeds), ends above our 64 x 32
  runs and below baselines' figure; our PPO2 with the same 2048 samples per iteration stepped as 8 envs x 256
  steps (15 seeds) ends within its spread and significantly above 64 x 32. So the layout is what holds our
  swimmer back there, likely through GAE: with 32-step segments of a 1000-step episode it bootstraps from the
  value after 32 steps, where swimmer's small, slow reward gives the value little to go on. Baselines'
  -v2 figure lies above all of these swimmer runs, CleanRL's included. On hopper, baselines' own layout, one env
  of 2048-step segments, ends level with 64 x 32 (the ladder's layout row) and closer to baselines' figure, so
  there the layout moves little. The large differences on Gymnasium's tasks between our paper-setting PPO2 and the
  published figures (the Gymnasium section above) come from the settings, which the ladder below takes apart
  one at a time.
ladder: |
  Each run changes one setting of baselines' configuration towards the paper's (5 seeds, in the same compiled
  program as the 15-seed run of baselines' configuration), and the last row of each task is our PPO2 at the
  paper's settings (the Gymnasium baseline's run). p: Welch's test against baselines' configuration.
ladder_after: |
  Per task, the setting that moves the return. Halfcheetah: the policy's std; with the paper's decaying std
  schedule in place of a learned log-std, PPO2 in baselines' configuration ends where our paper-setting PPO2
  does, far above both published columns (baselines' learned std starts at 1 and stays wide). Hopper: PPN's
  network; PPO2 on it (the shared encoder with its unit-length features, one trunk for policy and value) ends
  about where the paper's settings end, at the edge of significance with its 5 seeds. PPN's network lowers the
  mean on all four tasks (walker2d and swimmer near the edge of significance, halfcheetah within noise). Swimmer:
  the env layout; the same 2048 samples per iteration as 8 envs x 256 steps end significantly above 64 x 32 (15
  seeds), where the other rungs, the solver's included, are level. Walker2d: no single rung beyond noise at 5
  seeds (the std schedule is ahead in mean, PPN's network behind), while all the paper's settings together end
  lower. The value loss (Huber against squared), the initialisation, and our GAE at time limits with batch-wide
  advantage standardisation move no task beyond noise.
claim: |
  Each PPN run at the paper's settings on Gymnasium's tasks (the Gymnasium baseline's runs: d=1, d=2 and the
  best variant of the baseline experiment, the real state's terms at full weight) against the strongest PPO2
  found for its task: baselines' configuration, unless a rung of the ladder or the paper's settings beats it at
  p < 0.05 (on halfcheetah the std schedule does, on swimmer the 8 x 256 layout). Ant and humanoid have no
  calibration run, so their PPO2 is the paper's settings'. The variant's runs are
  `configs/sweeps/gym_real_state_full.yaml`, on all eight tasks. p: Welch's test; ahead or
  behind at p < 0.05, level otherwise. PPN in baselines' configuration is set against PPO2 on its own network
  in the next table.
claim_after: |
  Against a calibrated PPO2 the paper's headline, PPN level with or ahead of PPO2, does not survive at the
  paper's depth weighting on the locomotion tasks whose PPO2 the paper's settings held back: PPN d=1 and d=2
  are behind on hopper, walker2d and swimmer, and level on halfcheetah. With the real state's terms at full
  weight PPN d=2 is level with the calibrated PPO2 on hopper, where d=1 and d=2 are behind, level on
  halfcheetah as they are, and still behind on walker2d and on swimmer, whose strongest PPO2 owes its lead to
  the 8 x 256 layout. PPN stays ahead on inverted_double_pendulum (PPN's 5 seeds against 15 of PPO2) and level on
  inverted_pendulum, and on ant and humanoid, which have no calibrated baseline, it is level with the
  paper-setting PPO2 at d=1 and d=2; the variant is level on ant and ahead on humanoid.
# What the claim's prose says of each row of its table; the page writer refuses a page whose results disagree.
claim_verdicts:
  hopper: {d=1: behind, d=2: behind, d=2 with real state full weight: level}
  walker2d: {d=1: behind, d=2: behind, d=2 with real state full weight: behind}
  swimmer: {d=1: behind, d=2: behind, d=2 with real state full weight: behind}
  halfcheetah: {d=1: level, d=2: level, d=2 with real state full weight: level}
  inverted_pendulum: {d=1: level, d=2: level, d=2 with real state full weight: level}
  inverted_double_pendulum: {d=1: ahead, d=2: ahead, d=2 with real state full weight: ahead}
  humanoid: {d=1: level, d=2: level, d=2 with real state full weight: ahead}
  ant: {d=1: level, d=2: level, d=2 with real state full weight: level}
same_network: |
  PPN needs PPN's network (a shared encoder feeding the transition), and the ladder shows that network costs PPO2
  return. So each PPN run in baselines' configuration is set here against PPO2 in the same configuration on the
  same network, trained in the same program: the difference is the transition model and its losses alone.
same_network_after: |
  On the same network and settings PPN is level with PPO2 on all four tasks at both depths (PPO2 with 5 seeds);
  its mean is lower on hopper, walker2d and halfcheetah and about equal on swimmer. Most of PPN's gap to the
  strongest PPO2 is the network it needs, which costs PPO2 about as much, and the transition model does not win
  it back.
same_network_verdicts:
  hopper: {d=1: level, d=2: level}
  walker2d: {d=1: level, d=2: level}
  swimmer: {d=1: level, d=2: level}
  halfcheetah: {d=1: level, d=2: level}
experiments:
  baseline:
    title: "The baseline comparison: PPO2, PPN d=1, PPN d=2"
    question: |
      The paper's main comparison: PPO2 (PPN with alpha_r = 0, d_pi = 1, d_v = 0, the paper's Remark: same
      network, same loop) against PPN at depth 1 and 2 on the eight tasks. The optional row "PPO2 (baselines net)"
      is PPO2 with OpenAI baselines' separate 64x64 tanh actor and critic instead of PPN's network. The optional
      row "PPN d=2 (real state full weight)" is the variant that closes the hopper gap (`depth_weighting:
      real_state_full`, the hopper page), same seeds and settings otherwise.
    commands:
      - python -m ppn_jax.sweep configs/sweeps/baseline.yaml
      - python -m ppn_jax.sweep configs/sweeps/baseline_network.yaml
      - python -m ppn_jax.sweep configs/sweeps/baseline_real_state_full.yaml
    machines: >-
      ant, hopper, humanoid, walker2d, swimmer: H100; halfcheetah: H200; inverted_pendulum,
      inverted_double_pendulum and every baselines-network row: CPU. A task's three runs trained in one program.
      The real-state-full rows: humanoid's on the H100, the others on the CPU with mujoco and mujoco-mjx 4.1.0
      (swimmer's, hopper's, walker2d's, halfcheetah's and ant's: 4.2.0), one program per task, but walker2d's
      seeds 5-14, which trained in one program on the H200 to iteration 370 and then on the CPU, and
      halfcheetah's seeds 5-14, which trained in a program of their own; hopper's, walker2d's and halfcheetah's
      15 seeds train as three runs of 5, and such a row counts the seeds that have results.
    findings: |
      The baselines network is the strongest PPO2 on hopper and inverted_double_pendulum and level with PPN d=1
      on swimmer, so on hopper the shared unit-length encoder costs PPO2 too. On inverted_double_pendulum a seed
      ends at the cap (about 9355) or far below it, so the spread is wide with 5 seeds. Ant's and walker2d's
      normal-fit CDFs are the paper's analysis; on ant PPN d=2's distribution lies right of PPO2's. With the real
      state's terms at full weight, PPN d=2 ends every inverted_pendulum seed at the cap, as the other runs do, and
      on inverted_double_pendulum it is ahead of PPO2 and of PPN d=2 in mean with a smaller spread, neither
      significantly with 5 seeds; on swimmer it is ahead of PPO2 significantly and of PPN d=2 in mean, level
      with PPN d=1. On hopper, at 15 seeds, it is level with PPO2 and significantly ahead of PPN d=2, as the
      hopper page's 10 seeds of the same variant are; its seeds spread wider than there (a few end far below
      the rest). On walker2d, at 15 seeds, it is between PPN d=2 and PPO2 in mean, level with both; its seeds
      0-4 were its steadiest, and seeds 5-14 spread as wide as the other rows. On halfcheetah, at 15 seeds, it is
      behind PPO2 and PPN d=2 in mean, level with both, which are level with each other; its seeds 5-9 spread
      widest, one of them ending far below the rest. On ant it is level with PPN d=2 and, like it, significantly
      ahead of PPO2. On humanoid it is ahead of both PPO2 and PPN d=2 in mean, at the edge of significance
      against each (p just under 0.05), with the widest spread of the task's rows: its seeds span from as low as
      the other rows' weakest to as high as their best, and many more of them end high. Across the eight tasks
      the variant is nowhere behind PPO2 or PPN d=2 significantly: it gives up none of PPN's lead on ant and
      swimmer, closes the hopper gap, and moves humanoid up.
  hopper_gap:
    title: "Hopper: why PPN trails PPO2"
    question: |
      The losses follow the paper (they match an independent NumPy version of its objective, and PPO2 through the
      trainer matches an independently written PPO2 update), so the cause lies in what the objective does on this
      task. Each ablation changes one thing; PPO2 and PPN d=2 train in the same program as controls, 50 agents
      side by side, 5 seeds each; the controls, the real state at full weight, the two value-weight runs,
      no model gradients into the encoder, alpha_r=10 and 100, the standardised reward target, PPN d_pi=1 d_v=2
      d_r=2, the squared-loss pair and the projection-off pair also have seeds 5-9 (10 seeds), from programs of
      their own:

      | variant | what it tests |
      | --- | --- |
      | PPN d_pi=1 d_v=0 d_r=1 | PPO2's policy and value terms plus the reward head at the real state |
      | PPN d=1 (alpha_v=1) | the real state's value term at PPO2's weight despite the average over d_v + 1 terms |
      | PPN d_pi=1 d_v=2 d_r=2 | no policy term at depth 1 (which halves the real state's policy weight at d=2) |
      | real state full weight | `depth_weighting: real_state_full`: each head's real-state term at full weight plus the mean of its deeper terms |
      | no model gradients into the encoder | `encoder_model_gradients: false`: depth >= 1 terms train the transition and heads, not the encoder |
      | alpha_r=10, alpha_r=100 | a stronger reward signal (the normalised reward's loss is small) |
      | standardised reward target | `reward_target: standardized`: the reward head predicts the reward standardised over each batch |
      | no projection (PPO2 and PPN d=2) | `project_states: false`: no unit-length projection of the abstract state, in the encoder or the transition |
      | squared value loss (PPO2 and PPN d=2) | `regression_loss: squared` instead of Huber |

      The projection and value-loss runs change static fields, so each pair trains in a program of its own and is
      tested against the controls of the first program. Which PPO2 the paper compared with: its own implementation
      "with the same hyperparameters as the baselines implementation" without orthogonal initialisation, while
      Huber losses are named for PPN's implementation only, so its PPO2 most likely kept baselines' squared
      (clipped) value loss, and baselines' MuJoCo setting of separate policy and value networks
      (`value_network='copy'`), the baseline comparison's "PPO2 (baselines net)" row.

      The second Welch table tests the same runs against the baseline comparison's 15-seed PPO2 and PPN d=2 of
      the same configuration, trained in another program.
    commands:
      - >-
        python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppo2 hopper_ppn_d2
        hopper_ppn_dpi1_dv0_dr1 hopper_ppn_d1_av1 hopper_ppn_dpi1_dv2_dr2 hopper_ppn_d2_realfull
        hopper_ppn_d2_encstop hopper_ppn_d2_ar10 hopper_ppn_d2_ar100 hopper_ppn_d2_rstd
      - python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppo2_noproj hopper_ppn_d2_noproj
      - python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppo2_squared hopper_ppn_d2_squared
      - >-
        python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppo2_seed5 hopper_ppn_d2_seed5
        hopper_ppn_d2_realfull_seed5
      - python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppo2_squared_seed5 hopper_ppn_d2_squared_seed5
      - python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppo2_noproj_seed5 hopper_ppn_d2_noproj_seed5
      - >-
        python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppn_dpi1_dv0_dr1_seed5
        hopper_ppn_d1_av1_seed5
      - python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppn_d2_ar10_seed5
      - python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppn_d2_rstd_seed5
      - python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppn_d2_encstop_seed5
      - python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppn_dpi1_dv2_dr2_seed5
      - python -m ppn_jax.sweep configs/sweeps/hopper_gap.yaml --only hopper_ppn_d2_ar100_seed5
    machines: >-
      H200, the 50 agents of the first command in one program; the projection-off pair and the squared-loss pair:
      CPU with mujoco and mujoco-mjx 4.1.0, 10 agents in one program each; seeds 5-9: CPU (2 cores) with mujoco
      and mujoco-mjx 4.1.0, 15 agents in one program, and each pair's, 10; alpha_r=10's and 100's, the
      standardised target's, the encoder's without model gradients and PPN d_pi=1 d_v=2 d_r=2's alone, 5 agents
      each, with mujoco and mujoco-mjx 4.2.0
      (each result's summary holds its program's compile and training time, for the last command that trained
      it).
    controls_from: baseline
    pairs:
      - [PPO2 (squared loss), PPN d=2 (squared loss)]
      - [PPO2 (no projection), PPN d=2 (no projection)]
    findings: |
      - **The real state's weight closes most of the gap.** With the real state's terms at full weight, PPN d=2
        is level with PPO2 (against both PPO2 controls, at 10 and at 15 seeds) and ahead of PPN d=2 in mean
        against both: significantly against the 15-seed PPN d=2, within noise against its own 10-seed control.
        Its seeds 5-9 spread wider than seeds 0-4, so at 10 seeds it is no longer the steadiest run; PPN d=2's
        own mean rose with its seeds 5-9 as well. `configs/sweeps/baseline_real_state_full.yaml` runs the variant
        on all eight tasks at 15 seeds beside the baseline.
      - **It is not one head's weight alone.** Raising only the real state's value term to PPO2's weight (PPN
        d=1, alpha_v=1) does not help: at 10 seeds it is level with PPN d=2. Dropping the depth-1 policy term
        hurts: at 10 seeds significantly behind both PPO2 controls and behind both PPN d=2 controls in mean, not
        significantly. Keeping the deeper terms and adding
        the real state's at full weight, for every head, is what helps.
      - **The model's gradients help the encoder.** Stopping them makes PPN significantly worse than every
        control at 10 seeds, PPO2 and PPN d=2 alike: the depth rollout is not what costs PPN on hopper.
      - **The reward head's signal is not the cause.** alpha_r of 10 and 100 and the standardised target (all at
        10 seeds) are ahead of PPN d=2 in mean, none significantly. The reward head alone added
        to PPO2's terms, with no depth rollout (PPN d_pi=1 d_v=0 d_r=1), is level with PPO2 at 10 seeds: the auxiliary reward
        loss on the shared encoder neither costs PPO2 nor helps it on this task.
      - **The unit-length projection holds PPO2 back, not PPN.** At 10 seeds, without it PPO2 is ahead of both
        PPO2 controls in mean (not significantly), close to the baselines-network PPO2 of the baseline comparison,
        and ahead of both PPN d=2 controls and of PPN d=2 without it significantly; PPN d=2 without it is level
        with PPN d=2. So the gap widens when the projection goes: the shared network's projection costs PPO2 on
        hopper, and the real state's weight, not the network, is what costs PPN.
      - **With baselines' value loss the order turns to the paper's.** With the squared (clipped) value loss
        instead of Huber, at 10 seeds, PPO2 falls below both PPO2 controls in mean (significantly below the
        baseline's 15-seed PPO2) and PPN d=2 rises above both PPN d=2 controls (significantly above the baseline's
        15-seed one), so within the pair PPN d=2 is ahead of PPO2, at the edge of significance (the pair table).
        The paper's PPO2 most likely kept this loss, so on hopper the paper's order is what this setting gives:
        the Huber value loss suits PPO2 on this task and the squared one suits PPN.
      - **The paper's own hopper does not show the gap.** On Gymnasium's Hopper-v4 (the -v2 task's model,
        observation, reward and termination; the Gymnasium baseline comparison below), with these same settings
        and the Huber value loss, PPO2 and PPN are level at both depths at 15 seeds, PPN d=1 ahead in mean. The
        gap belongs to brax's hopper port at these settings, not to the task the paper ran.
  clipping:
    title: "Grounded vs ungrounded clipping, PPN d=2"
    question: |
      The paper's first question: clipping every depth's heads around the old parameters at the real later states
      (grounded) or along the old parameters' own depth rollout (ungrounded), 5 seeds each. The paper has
      grounded ahead on most tasks (Hopper 2172 against 1356, Walker2d 2937 against 1717). The transition
      ablation evaluates each final policy with the usual closed loop (mpc), with two actions planned through the
      learned model from one real state (trajectory), and with one sampled action repeated twice (repeat).
    commands:
      - python -m ppn_jax.sweep configs/sweeps/clipping.yaml
    machines: >-
      ant, humanoid: H100; halfcheetah: H200; hopper, walker2d, swimmer, the pendulums' grounded runs: CPU; the
      pendulums' ungrounded runs: CPU with mujoco and mujoco-mjx 4.1.0. A task's pair trained in one program,
      except the pendulums' ungrounded runs, which trained alone.
    findings: |
      No difference between the schemes is significant with 5 seeds: grounded is ahead in mean on humanoid,
      swimmer and inverted_pendulum, ungrounded on ant, hopper and inverted_double_pendulum, and the two are level
      on halfcheetah and walker2d. The transition ablation separates them clearly: on every task but swimmer
      (which learns little) the grounded model's open-loop plans keep more of its closed-loop return than the
      ungrounded model's, and on the pendulums, humanoid and walker2d the ungrounded plans do no better, or barely
      better, than repeating one action. Ungrounded clipping lets the model drift from the real states.

      The ungrounded clipped ratio is computed without overflow (docs/ppn.md): written as a product, the ratio
      became 0 where the old model's prediction lay far from the taken action (dropping that term and its
      gradient) and NaN where one factor overflowed. The pendulums' ungrounded runs were trained with the exact
      ratio; the same command with the product formula, same seeds and dependencies, gives inverted_double_pendulum
      one seed of five at its cap instead of five, so that difference comes from the ratio's computation.
  heads:
    title: "Clipped vs unclipped value and reward heads, PPN d=2"
    question: |
      Whether the value and reward heads need their clip (the policy ratio stays clipped), on ant and walker2d,
      5 seeds.
    commands:
      - python -m ppn_jax.sweep configs/sweeps/heads.yaml
    machines: "ant: H100; walker2d: H200 to iteration 270, then CPU."
    findings: |
      Unclipped heads are level with clipped ones on both tasks (walker2d's unclipped run ahead in mean, within
      noise): at d = 2 the heads' clip is not what makes PPN work on these tasks.
  depth:
    title: "Depth and the transition ablation, PPN d = 1, 2, 5, 10"
    question: |
      How depth changes PPN, on ant and walker2d, 5 seeds, the four depths of a task in one program; with the
      transition ablation at each run's own depth (plans of d actions).
    commands:
      - python -m ppn_jax.sweep configs/sweeps/depth.yaml
    machines: "ant: H100 (the ablation on the CPU); walker2d: CPU to iteration 100, then H200 (the ablation on the
      CPU)."
    findings: |
      Depth 1 and 2 are level on ant, depth 5 and 10 behind in mean (within noise with 5 seeds); on walker2d d = 2 is ahead of d = 1 in mean and d = 5
      and 10 behind, the paper's shape for Walker2d-v2. Open-loop plans keep most of the closed loop's return at
      d = 2 and less with every further step of depth, and repeating one action keeps much less: the model plans,
      and its plans decay with length. Walker2d forgives a repeated action over two steps, so d = 2 hardly tests
      the model there.
  reset_states:
    title: "Fresh states once per segment: the learning check of reset_states: per_segment"
    question: |
      `reset_states: per_segment` restarts an env whose episode ended from a fresh state drawn when its segment
      began, instead of one drawn at that step (`every_step`, the default); it is cheaper
      (docs/benchmarks-details.md, its mechanisms' table) but not exact, as an env that ends twice in one segment
      restarts both episodes from one state.
      PPO2 and PPN d=2 with it, 5 seeds, 1M steps, on hopper and walker2d, whose episodes end most often, and on
      the two pendulums, whose episodes end often until the pole is balanced, tested
      against the baseline comparison's every_step runs of the same settings (15 seeds; 5 on
      inverted_double_pendulum).
    commands:
      - >-
        python -m ppn_jax.sweep configs/sweeps/reset_states.yaml --only hopper_ppo2_per_segment
        hopper_ppn_d2_per_segment
      - >-
        python -m ppn_jax.sweep configs/sweeps/reset_states.yaml --only walker2d_ppo2_per_segment
        walker2d_ppn_d2_per_segment
      - >-
        python -m ppn_jax.sweep configs/sweeps/reset_states.yaml --only inverted_pendulum_ppo2_per_segment
        inverted_pendulum_ppn_d2_per_segment
      - >-
        python -m ppn_jax.sweep configs/sweeps/reset_states.yaml --only inverted_double_pendulum_ppo2_per_segment
        inverted_double_pendulum_ppn_d2_per_segment
    machines: >-
      CPU (2 cores) with jax 0.10.2, mujoco and mujoco-mjx 4.1.0, brax 0.14.2, a task's two runs in one program
      (hopper's and walker2d's side by side); the controls as in the baseline comparison.
    controls_from: baseline
    findings: |
      PPN d=2 learns with per_segment as with every_step on all four tasks: within noise of its every_step control on
      hopper, walker2d and the pendulums (ahead in mean on hopper and walker2d). PPO2 does not: on hopper and
      walker2d, whose episodes end most often, it is well behind its 15-seed every_step control in mean, significantly
      on walker2d and nearly so on hopper (before any correction for the table's several tests), while on the
      pendulums it is level (every seed at the cap on inverted_pendulum). With 5 seeds of such noisy tasks that is no
      proof of a cost, but it is no evidence of parity either, so the default stays every_step, which is exact, and
      per_segment stays an opt-in for speed where a task's episodes rarely end early.
  gym_baseline:
    title: "The baseline comparison on Gymnasium's tasks"
    question: |
      PPO2, PPN d=1 and PPN d=2 on the `gym/` tasks (each as its `:newton4` variant), 15 seeds (5 on
      InvertedDoublePendulum), 1M steps, the paper's settings. The variant row "PPN d=2 (real state full weight)"
      is the baseline experiment's best PPN variant (`depth_weighting: real_state_full`), same seeds and settings
      otherwise.
    commands:
      - python -m ppn_jax.sweep configs/sweeps/gym_baseline.yaml
      - python -m ppn_jax.sweep configs/sweeps/gym_real_state_full.yaml
    machines: >-
      gym/InvertedPendulum-v4 and gym/InvertedDoublePendulum-v4: CPU (2 cores) with jax 0.10.2, mujoco and
      mujoco-mjx 4.1.0 and gymnasium 1.4.0, each task's three runs in one program (45 and 15 agents).
      gym/Swimmer-v4: H100, each run its own program (15 agents); PPN d=1 trained its last 50 of 490 iterations
      on the CPU (mujoco and mujoco-mjx 4.2.0), resumed from its checkpoint. gym/Hopper-v4, gym/Walker2d-v4 and
      gym/HalfCheetah-v4: H200, each task's three runs in one program (45 agents). gym/Ant-v4: H100 with jax
      0.11.2, mujoco 4.0.1 and mujoco-mjx 3.17.0, the three runs in one program (45 agents), stopped at a
      deadline after iteration 370 of 490 and resumed from its checkpoint. gym/Humanoid-v4: the same H100 and
      versions, the three runs in one program (45 agents), stopped at deadlines after iterations 170 and 370 of
      490 and resumed from its checkpoints. The real-state-full rows: the pendulums' and swimmer's, and hopper's and
      walker2d's seeds 0-4, on the CPU with mujoco and mujoco-mjx 4.2.0, each its own program (walker2d's stopped
      after iteration 20 and resumed from its checkpoint); hopper's seeds 5-14 on an H200 with jax 0.11.2, mujoco
      4.0.1 and mujoco-mjx 3.17.0, in one program (10 agents); on an H100 with the same versions, walker2d's seeds
      5-14 in one program (10 agents), ant's (15 agents), and halfcheetah's 15 seeds in one program, stopped at a
      deadline after iteration 220 of 490 and resumed from its checkpoint on the same card; humanoid's 15 seeds
      on an H200 with the same versions, in one program, stopped at a deadline after iteration 190 of 490 and
      resumed from its checkpoint on the same card.
    findings: |
      On inverted_double_pendulum every seed's final policy reaches the episode's cap in the deterministic
      evaluation, PPO2's as well: the training returns, which include the sampling noise, are what separates the
      three. On inverted_pendulum all three reach the cap in training and evaluation, PPN d=1 on all seeds but
      one. On swimmer every variant has seeds that swim forward and seeds that end near zero or backward, in
      training and in the evaluation alike, hence spreads comparable to the means. In mean none ends above its
      first logged return, that of the episodes ending after about 65K steps (the figure): all three drop after
      those first episodes and climb back over the rest of the run. On hopper and walker2d every variant has
      seeds that learn to hop or walk far and seeds that do not, hence spreads of about half the mean; on hopper
      the mean curves flatten or dip over the last fifth of the run, on walker2d they still rise. On halfcheetah
      every seed of every variant runs forward, all three still climb at 1M steps, PPO2 leads from early in the
      run, and the deterministic evaluation is above the training return for all three. On ant every seed of
      every variant ends above the paper's PPN, PPO2's seeds with the smallest spread; the three mean curves lie
      on one another from start to end and still climb steeply at 1M steps, and the deterministic evaluation is
      far above the training return for all three. On humanoid the three mean curves lie on one another for
      most of the run and part over its last fifth, where PPN d=2 climbs steeply; its spread comes from a few
      seeds that end at more than twice PPO2's best, while its other seeds end where PPO2's do. PPN d=1's seeds
      are the steadiest and mostly end below PPO2's middle. The variant row, the real state's terms at full
      weight, is ahead of both PPO2 and PPN d=2 on hopper, as on brax's hopper (the baseline page), and level
      with both on the other tasks: on walker2d and ant with the highest mean of the four rows, on halfcheetah
      between PPN d=2 and PPO2. On humanoid it has the highest mean of the four rows and is ahead of PPO2, where
      PPN d=2 is at the edge of significance, but level with PPN d=2: six of its 15 seeds end above PPO2's best
      and two below PPO2's median.
  ppn_check_983k:
    title: "A first check on hopper, PPO2 and PPN d=2 at 983K steps"
    question: |
      The first learning check, 5 seeds each in one program, stopped at its deadline after iteration 480 of 490
      (983,040 steps per seed); the baseline comparison repeats it at 15 seeds and 1M steps.
    commands:
      - python -m ppn_jax.sweep configs/sweeps/ppn_check.yaml --only hopper_ppo2 hopper_ppn_d2
    machines: H200.
    findings: |
      Both learn to hop; PPO2 is ahead in mean, within noise, as the baseline comparison later confirmed with
      more seeds.
  more_tasks:
    title: "Beyond the paper's tasks: PPO2 and PPN d=2"
    question: |
      The paper's comparison on tasks it did not run: brax's reacher and pusher and MuJoCo Playground's DM
      Control Suite tasks CartpoleSwingup, PointMass and CheetahRun (the last with fresh states once per segment,
      since its reset simulates 200 steps), 5 seeds, 1M steps, the paper's hyperparameters. A task without a row
      has no results yet.
    commands:
      - python -m ppn_jax.sweep configs/sweeps/more_tasks.yaml --only reacher_ppo2 reacher_ppn_d2
      - python -m ppn_jax.sweep configs/sweeps/more_tasks.yaml --only pusher_ppo2 pusher_ppn_d2
      - >-
        python -m ppn_jax.sweep configs/sweeps/more_tasks.yaml --only playground-CartpoleSwingup_ppo2
        playground-CartpoleSwingup_ppn_d2
      - >-
        python -m ppn_jax.sweep configs/sweeps/more_tasks.yaml --only playground-PointMass_ppo2
        playground-PointMass_ppn_d2
    machines: >-
      reacher and CartpoleSwingup: CPU with mujoco and mujoco-mjx 4.1.0, playground 0.2.0; PointMass: CPU (2 cores,
      shared with another run) with mujoco and mujoco-mjx 4.2.0, playground 0.2.0; pusher: H100; a task's two
      runs in one program.
    findings: |
      - On reacher both learn: the training return rises over the whole run (the figure), and the deterministic
        evaluation, without the exploration noise, scores far above it. PPO2 is ahead of PPN d=2 significantly
        in training return, and in mean in the evaluation, with small spreads for both.
      - On pusher both learn steadily over the whole run and are still climbing at 1M steps (the figure); the
        deterministic evaluation, without the exploration noise, scores above the training return. PPO2 is
        ahead of PPN d=2 in mean in training and in the evaluation, within noise; PPN d=2's best seed is the
        best evaluated policy of either.
      - On CartpoleSwingup neither solves the task in 1M steps: a pole swung up and balanced earns close to 1
        per step, about 1000 per episode, and both stay far below that. The first logged returns (after about
        65K steps, when the first 1000-step episodes end) are already near the level where both stay for the rest
        of the run; one PPN d=2 seed falls to about 0 early on and stays there. The two are
        level in training return and in the evaluation. MuJoCo Playground's own PPO settings for this task train
        for tens of millions of steps.
      - On PointMass the seeds split: the reward is near zero except close to the target, so a seed whose
        policy finds the target climbs to near the task's maximum of 1000 per episode, and one that does not
        stays near 0 for the whole run, hence the spreads as wide as the means. More of PPO2's seeds than of PPN
        d=2's find it, so PPO2 is ahead in mean; with 5 seeds of such a split the two are level within noise.
  calibration:
    title: "Calibration: PPO2 in baselines' configuration, and the ladder to the paper's settings"
    question: |
      Every run of the calibration sweep: PPO2 in baselines' configuration (15 seeds), the ladder's one-setting
      changes (5 seeds), and, where trained, PPO2 on PPN's network and PPN at depth 1 and 2 on the calibrated
      settings.
    commands:
      - python -m ppn_jax.sweep configs/sweeps/calibration.yaml
    machines: >-
      gym/Hopper-v4, gym/Walker2d-v4 and gym/HalfCheetah-v4: H100 with jax 0.11.2, mujoco 4.0.1, mujoco-mjx
      3.17.0 and gymnasium 1.4.0, each task's five runs in one program (35 agents); walker2d stopped at
      deadlines after iterations 10 and 460 of 490 and resumed from its checkpoints. gym/Swimmer-v4:newton4's
      five runs (35 agents, 4m35s of training after a 68 s compile) and hopper's PPO2 and PPN on PPN's network
      (35 agents in one program, stopped at deadlines after iterations 10 and 470 and resumed): H200 with the
      same versions and brax 0.14.2. gym/InvertedPendulum-v4 and
      gym/InvertedDoublePendulum-v4: CPU (2 cores) with jax 0.10.2, mujoco and mujoco-mjx 4.2.0 and gymnasium
      1.4.0, one program each (15 agents), as were swimmer on Gymnasium's own solver settings (5 agents), in
      the 8 x 256 layout (seeds 0-2, 3-4 and 5-14, as three parts of one run) and hopper in the 1 x 2048 layout
      (seeds 0-4 and 5-14 as two parts of one run: 49 and 84 min of training). Walker2d's, halfcheetah's and swimmer's PPO2 and PPN on PPN's network: H200
      with the same versions, one program of 35 agents per task (training 6m38s, 3m18s and 4m42s after compiles
      of 105 s, 59 s and 75 s).
  cleanrl:
    title: "CleanRL's own PPO on Gymnasium's CPU swimmer"
    question: |
      CleanRL's `ppo_continuous_action.py` (commit 016ca33; baselines' configuration: one env, 2048-step segments,
      the same hyperparameters; PyTorch), its algorithm unchanged (its TensorBoard logging left out, and the
      observation space passed to `TransformObservation`, which Gymnasium 1.4 requires), on Gymnasium's own
      Swimmer-v4 (MuJoCo on the CPU, float64),
      1M steps (999,424: 488 iterations), 3 seeds: the swimmer that baselines' figure and ours disagree on,
      trained by a second implementation on the original simulator. The final return is ours: the mean return
      of the episodes of its last 10 iterations (`bench/cleanrl_result.py` reads CleanRL's log).
    commands:
      - "git clone https://github.com/vwxyzjn/cleanrl /tmp/cleanrl && git -C /tmp/cleanrl checkout 016ca33"
      - "for s in 1 2 3; do python /tmp/cleanrl/cleanrl/ppo_continuous_action.py --env-id Swimmer-v4 --seed $s --no-cuda > /tmp/swimmer_s$s.log; done"
      - "python bench/cleanrl_result.py --task gym/Swimmer-v4 --logs /tmp/swimmer_s1.log /tmp/swimmer_s2.log /tmp/swimmer_s3.log --total_steps 999424 --version 016ca33 --command 'ppo_continuous_action.py --env-id Swimmer-v4 --seed S --no-cuda' --out results/cleanrl/gym-Swimmer-v4_ppo2_cleanrl.json"
    machines: >-
      CPU (2 cores, one run at a time, one thread each) with torch 2.13.0, gymnasium 1.4.0 and mujoco 4.2.0.
  smoke:
    title: "Smoke sweep on the toy task"
    question: |
      The whole pipeline (sweep, results, report) in seconds on any machine: PPO2, PPN d=1 and d=2 on toy_balance,
      3 seeds, 20K steps.
    commands:
      - python -m ppn_jax.sweep configs/sweeps/smoke.yaml
    machines: CPU.
