# The words of docs/benchmarks.md (`cards`) and docs/benchmarks-details.md (the rest); `python bench/report.py` adds
# every number from bench/results/*.json.
cards:
  intro: |
    Written by `python bench/report.py` from `bench/results/*.json`: one table per machine, each row a result
    file's headline figures (env steps per second count every agent's steps). Each result's own table, what it
    shows, the goals and what holds them, and what each speed mechanism measured:
    [the detailed page](benchmarks-details.md). The commands:

    ```bash
    python bench/throughput.py --task ant --setting throughput     # raw MJX, PPO2, PPN by depth, brax's PPO
    python bench/throughput.py --task ant --setting paper          # the same at 64 envs x 15 seeds
    python bench/paper_run.py --task ant                           # the paper's study as one train.py command
    python bench/kernels.py --task ant --algo ppn --depth 2 --seeds 15 --out bench/results
    python bench/scaling.py --task ant                             # cost against envs and seeds
    python bench/gym_tasks.py --measure speed                      # the gym/ tasks' raw speed
    python bench/gym_tasks.py --measure agreement                  # the gym/ tasks against Gymnasium (CPU)
    python bench/study_run.py configs/sweeps/baseline.yaml         # the whole paper study (--tasks: a part)
    python bench/line_search.py                                    # MJX's line search, its fixed loop or stopped early
    python bench/report.py                                         # both pages
    ```
method: |
  `bench/throughput.py` measures, in one process on one card, env steps per second (all agents' steps counted) of
  the raw MJX simulator (random actions in one `lax.scan`), our PPO2 (also with one epoch, with per-segment
  reset states, with minibatches gathered by index and with bfloat16 layers), our PPN at several depths
  (`--depths`; `--scanned_depths` adds the depth rollout as a loop, `--gathered_depths` minibatches gathered by
  index, `--bfloat16_depths` bfloat16 layers) and
  brax's PPO at the same sizes (one seed; its own `training/sps` of its last epoch). Every variant compiles first,
  all of them concurrently (so each compile time is that of one among several), then runs one warm-up call and is
  timed over 3 calls of 5 iterations. Two settings: *throughput*, 4096 envs x 32 steps, one seed; *paper*, the
  paper's 64 envs x 32 steps with 15 seeds vmapped in one program. It writes
  `bench/results/<card>-<task>-<setting>.json` and prints a table of ratios.

  ```bash
  python bench/throughput.py --task ant --setting throughput
  python bench/throughput.py --task ant --setting paper
  python bench/report.py     # this page
  ```

  brax 0.14.2 calls `jax.device_put_replicated`, which jax 0.11 removed; the script installs a stand-in for its own
  run only. `--no_brax`, `--without`, `--depths`, `--num_envs`, `--seeds`, `--iterations`, `--calls` shrink a run
  (the test suite runs it on the toy task). The time split below each table comes from the variants' differences:
  one epoch against ten isolates the updates, the raw simulator the rollout's own work.
  `bench/gym_tasks.py` measures the `gym/` tasks (Gymnasium's own models on MJX): `--measure speed`, the raw env
  steps per second (each env step the task's whole frame skip, random actions, 960 envs as 15 seeds x 64) of
  every task with its own options and with each named variant, beside brax's MJX port of the same task, all in
  one process on one card; `--measure agreement`, how far each task and variant lands from Gymnasium's own CPU
  environment. Errors there are relative: the largest |ours - Gymnasium| over the observation, divided by
  1 + max |Gymnasium's observation|, and the reward's error divided by 1 + |reward|, over 50 steps each started
  from Gymnasium's state ("re-synced"); "free-running" starts both from one reset state and feeds both the same
  actions, and gives the first step at which the observations part by more than 1% of their scale ("none in N":
  together until an episode ended at step N, or for all 200 steps).

  ```bash
  python bench/gym_tasks.py --measure speed        # on the GPU
  python bench/gym_tasks.py --measure agreement    # needs gymnasium; any device
  ```
  `bench/scaling.py` measures how cost grows with work: env steps per second of the raw simulator, our PPO2 and
  our PPN d=2 against the number of envs of one agent (64 to 16384) and against the number of agents vmapped in
  one program (1 to 64, 64 envs each), in one process on one card; `python bench/report.py` draws its figure.

  ```bash
  python bench/scaling.py --task ant               # on the GPU
  ```
  `bench/paper_run.py` times the paper's study as a user runs it: one `train.py` command (15 seeds x 1M steps,
  PPN d=2, the final evaluation on) from a fresh compilation cache, each start its own process, then a short
  start of the same program from the cache it left; each start's wall time beside its run's own split of the
  start (task, init, trace, XLA), training and evaluation. `--tag NAME` keeps a run under XLA flags apart.
  `--in_turn` adds a third start, fresh from an empty cache of its own, with the final evaluation's compile,
  which a start runs on a thread while the chunks train, done after training (`bench/in_turn.py`): the
  difference in wall time is what that thread saves.

  ```bash
  python bench/paper_run.py --task ant             # on the GPU
  XLA_FLAGS=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL python bench/paper_run.py --task ant --tag cmdbuf
  python bench/paper_run.py --task ant --in_turn --tag in-turn
  ```
  `bench/kernels.py` counts the kernels of one training iteration where they repeat, from its optimized HLO on
  the card it runs on: per rollout step, epoch and minibatch step, with the op names that dominate each body
  (a fusion or a library call is one kernel; loops whose trip count depends on the data, such as MJX's
  constraint solver, are listed and left out of the totals). It writes `bench/results/kernels-<card>-...json`.

  ```bash
  python bench/kernels.py --task ant --algo ppn --depth 2 --seeds 15 --out bench/results
  ```
goals:
  intro: |
    ## Goals

    The targets this page works toward, for ant, each figure computed from the result file its row names (brax's
    PPO was measured beside ours in the H100 throughput run, by the code before the flat optimiser, the heads'
    one matmul and the batched reset, and in the H200 with-brax run, by the code with them; the heads have been
    evaluated one by one again since (the mechanisms' table says why); "paper-run" files come from
    `bench/paper_run.py`). Below the table, what holds each goal measured and not met, by the measurement that
    shows it.
  rows:
    - what: "throughput setting: PPO2 / brax PPO (H200, with the flat optimiser, the heads as one matmul and the batched reset)"
      file: h200-ant-throughput-with-brax.json
      of: ppo2_sps
      over: brax_ppo_sps
      goal: {at_least: 2.0}
    - what: "throughput setting: PPO2 / brax PPO (H100, before those three)"
      file: h100-ant-throughput.json
      of: ppo2_sps
      over: brax_ppo_sps
      goal: {at_least: 2.0}
      why: |
        PPO2's own updates (the next row's why): brax's PPO runs the same ten epochs on the same batch, so the
        ratio moves only with what one update step costs in each, and both steps are chains of small kernels.
    - what: "throughput setting: PPO2 / raw simulator"
      file: h200-ant-throughput.json
      of: ppo2_sps
      over: raw_env_sps
      goal: {at_least: 0.8}
      why: |
        the updates alone forbid it. Ten epochs of updates cost a time of the simulator's own order per sample
        (the time split under the H200 throughput table), so even a rollout whose own work cost nothing
        would leave PPO2 at the next row's ratio, below the goal; the rollout's own work, which per-segment reset
        states trim (the H100 table's per-segment row), comes on top. The goal needs updates several times
        cheaper: fewer epochs or larger minibatches, which change the algorithm.
    - what: "throughput setting: PPO2 / raw simulator, with a rollout that cost nothing"
      file: h200-ant-throughput.json
      of: split.ceiling_without_rollout
      goal: {at_least: 0.8}
    - what: "throughput setting: PPN d=2 / PPO2 (H200, with the flat optimiser, the heads as one matmul and the batched reset)"
      file: h200-ant-throughput-with-brax.json
      of: ppn_sps.2
      over: ppo2_sps
      goal: {at_least: 0.85}
      why: |
        PPN's updates, not their kernel count. The table's microseconds per env step put PPN d=2's update at
        several times PPO2's (each minus the raw simulator's); spread over the iteration's 320 minibatch steps
        that is a few tenths of a millisecond a step more than PPO2's, where the step's 79 kernels launch in about
        0.2 ms (the paper run's rate, about 2.7 us a kernel). At 4096 envs a minibatch is 4096 windows, so the
        depth rollout's matmuls on d + 1 states each, forward and backward, hold the time: fewer kernels cannot
        lift the ratio, only less arithmetic per sample. The heads' one matmul, in this figure, cost PPN d=2 more
        than a fifth of its throughput in this setting (the H100 heads table at 4096 envs: 0.77 of the heads one
        by one), which is why the heads are evaluated one by one again; PPO2 beside that code is not measured.
    - what: "throughput setting: PPN d=2 / PPO2 (H100, before those three)"
      file: h100-ant-throughput.json
      of: ppn_unrolled_sps.2
      over: ppo2_sps
      goal: {at_least: 0.85}
      why: |
        PPN's updates, not its rollout: the rollout is PPO2's, and PPN's extra time per sample (the time split's
        last line) is what its loss adds, the heads evaluated on d + 1 states of each window instead of one and
        the transition between them, forward and backward, ten epochs over. At d=2 that extra is larger than
        PPO2's whole update time, so the ratio could reach the goal only with an update step several times
        cheaper than PPO2's own.
    - what: "throughput setting: PPN d=10 / PPO2"
      file: h100-ant-throughput.json
      of: ppn_unrolled_sps.10
      over: ppo2_sps
      goal: {at_least: 0.5}
      why: |
        the same cause, eleven states per window: the extra time per sample grows with depth, about linearly
        from d=2 on (the time split's last line of the H200 run, d=1 to d=10).
    - what: "paper setting: 15 seeds x 1M steps, PPN d=2, one command, wall time with compile"
      file: h100-ant-paper-run.json
      of: starts.fresh.wall_s
      unit: " s"
      digits: 0
      goal: {at_most: 60}
      why: |
        training alone takes longer than the goal (the train s column of the H100 paper-run table without
        XLA_FLAGS). It is a chain of 156,800 minibatch steps (490 iterations x 10 epochs x 32 minibatches), each
        waiting for the one before, and each step's work, 15 agents' updates of 128-wide networks on 64 windows, is
        far too small to fill the card: the time is the chain's length times one step's latency, not the work.
        XLA's command buffers, the lever aimed at that latency, left training within a few percent (the mechanisms' table).
        Meeting the goal needs fewer sequential steps (larger minibatches or fewer epochs, which change the
        algorithm) or a minibatch step several times faster; the start and the evaluation come on top.
    - what: "paper setting, as above, on an H200 with the flat optimiser, the heads as one matmul and the batched reset"
      file: h200-ant-paper-run.json
      of: starts.fresh.wall_s
      unit: " s"
      digits: 0
      goal: {at_most: 60}
      why: |
        the compile and the training each take most of the goal (the H200 paper-run table's fresh row). Training
        runs 490 iterations of the H200 kernel count's 61,722 kernels, about 2.7 us a kernel, and the 32 rollout
        steps hold 35,264 of each iteration's kernels, the update's 10 epochs 25,630. So even the next row's goal
        met, 40 kernels per minibatch step, would leave 49,242 kernels an iteration, about 66 s of training at the
        same rate: the goal needs a cheaper env step (MJX's ant, five physics substeps a step, 1,040 of the
        rollout step's 1,102 kernels) as much as a cheaper update. The compile alone varies by machine: another
        H200 compiled the program before the batched reset in 46.6 s (the in-turn table), this one in 63.2.
    - what: "kernels per PPN d=2 minibatch step (H200, with the heads as one matmul)"
      file: kernels-NVIDIA_H200-ant-ppn-d2-one-matmul.json
      of: loop.minibatch step
      digits: 0
      goal: {at_most: 40}
      why: |
        the step's forward and backward matmuls alone are 20 kernels (the table's gemm fusions: the encoder, the
        transition twice and the heads, each layer's forward, input gradient and weight gradient), its reductions
        (the loss's means, the bias gradients, the global norm) 12 and its writes of the step's metrics into the
        epoch's stacked outputs 11; the flat optimiser and the heads' one matmul took it from 96 to 79 (the
        per-array table), the same code counts 78 on an H100, and summing the metrics in the loops' carries
        instead of stacking them takes 5 more off (the H100 summed-metrics table), 2.6% of the iteration's
        kernels. Reaching 40 needs the layers' backward passes fused across layers, which XLA does not do for dots.
    - what: "one step of gym/Hopper-v4:newton4 (H200, 15 envs)"
      file: h200-gym-speed-15-envs.json
      of: num_envs
      over: sps.Hopper-v4:newton4
      unit: " s"
      digits: 4
      goal: {at_most: 0.002}
      why: |
        the kernel count of its env step (the CPU hopper table): about 4,700 counted kernels a step, and on top of
        them the constraint solver's data-dependent loops, four physics steps of four RK4 stages each, each stage
        up to 4 solver iterations of about 220 kernels, every iteration waiting on its loop's condition before the
        next starts. At 960 envs a step takes about as long (the 960-env table), so the batch does not hold it:
        the chain of small kernels does. XLA's command buffers over while loops and conditionals, the lever that
        keeps those loops on the card, shortened the step by a few percent (the two 15-env tables, one machine),
        so the loops' launches and their host round trips are not what holds it; fewer kernels per solver
        iteration, or fewer iterations, are.
    - what: "the whole paper study, `python -m ppn_jax.sweep configs/sweeps/baseline.yaml`, on one H100"
      file: h100-baseline-sweep.json
      of: wall_s
      unit: " s"
      digits: 0
      goal: {at_most: 1200}
      why: |
        not measured whole yet, and the tasks timed so far (the H100 sweep table) already take more than the
        goal. `python bench/study_run.py configs/sweeps/baseline.yaml` times it, whole or in parts (`--tasks`)
        whose walls it sums once every task is timed: eight programs (a task's PPO2, PPN d=1 and d=2 train as
        one, 45 agents), each compiled and trained in turn, each of 490 iterations of 32 env steps that follow
        one another. What holds it is the env step of halfcheetah, hopper, walker2d and swimmer: on top of its
        counted kernels, each physics step runs MuJoCo's solver loop, up to 4 iterations (8 for swimmer) of about
        1,820 kernels, 96% of them the line search's 50 passes of fixed length (the CPU halfcheetah table), while
        ant's whole env step counts 2,824. At the raw simulator's rates in the H100 line-search table (MJX's loop,
        2,880 envs, random actions), those four tasks' 45 agents x 1M steps take, together, most of the goal's 20
        minutes before anything is learned or compiled. Stopping the line search with the batch's longest search
        saves less on the card than the kernel counts suggest (the same table).
    - what: "compile of one training program, first start"
      file: h100-ant-paper-run.json
      of: starts.fresh.compile_s
      unit: " s"
      digits: 1
      goal: {at_most: 25}
      why: |
        XLA's compile of the training program alone is above the goal (the table's xla column): the evaluation's
        compile already runs during training (the mechanisms' table), and building the task, the init program and
        tracing take seconds each, so what is left is the one training program: MJX's
        step inside the rollout's scan, and the loss's forward and backward pass, its depth rollout unrolled, inside
        the minibatch loop.
        The command-buffer run's shorter compile is mostly the pair's order, not the flag (the mechanisms' table).
    - what: "compile of one training program, cached start"
      file: h100-ant-paper-run.json
      of: starts.cached.compile_s
      unit: " s"
      digits: 1
      goal: {at_most: 3}
      why: |
        the trace is read back in a fraction of a second and the task and the init program cost little (the
        cached row's task, init and trace columns); reading XLA's compiled training program back from the
        persistent cache and loading it onto the card (the xla column) takes longer than the goal by itself. On a
        2-core CPU the same read takes about a second (the mechanisms' table), so what holds the goal is loading a large GPU
        executable, not compiling anything: only a smaller training program would load faster.
runs:
  kernels-NVIDIA_H200-ant-ppn-d2-one-matmul.json: |
    `python bench/kernels.py --task ant --algo ppn --depth 2 --seeds 15 --out bench/results` on one NVIDIA H200
    (mujoco-mjx 3.17.0, brax 0.14.2), by the code with the heads as one matmul (commit 5a3a167). The rollout step's inner loop of 5 is the env step's five physics substeps
    (brax's `n_frames`), 1,040 of its 1,102 kernels: the 32 rollout steps are 35,264 of the iteration's 61,722
    kernels and the 10 epochs of the update 25,630, so the simulator, not the update, holds most of them. The
    segment's fresh states come from one batched reset before the rollout's loop (the loop of 4 before it, and
    among the kernels outside the loops), their keys from the scan over steps before that. The minibatch step's
    79 are the encoder, the transition twice and the heads as one matmul, forward and backward, and the
    global-norm clip and Adam on one flat vector.
  kernels-NVIDIA_H200-ant-ppn-d2-step-resets.json: |
    The same count, same card and versions, with each step's fresh states made inside the rollout step: the one
    batched reset takes the rollout step from 1,275 kernels to 1,102 and the iteration from 66,834 to 61,722.
    Timed in the two H200 paper-run tables of one machine.
  kernels-NVIDIA_H200-ant-ppn-d2-per-array.json: |
    The same count, same card and versions, with the optimiser run on each parameter array and the heads one by
    one: the minibatch step's 96 against 79 is what the two levers save together, ten epochs of 32 over (the
    iteration's 72,298 against 66,834).
  kernels-NVIDIA_H200-ant-ppo2-step-resets.json: |
    The same for PPO2 on the same card, with each step's fresh states made inside the rollout step: the rollout
    is PPN's, the same 40,800 kernels, the minibatch step 45. The batched reset changes only the rollout, which
    the two share.
  kernels-NVIDIA_H200-ant-ppo2-per-array.json: |
    PPO2's count before the same two levers, same card and versions: 48 kernels per minibatch step.
  kernels-cpu-ant-ppn-d2.json: |
    `python bench/kernels.py --task ant --algo ppn --depth 2 --seeds 15 --out bench/results` on a 2-core CPU
    (mujoco-mjx 4.2.0). XLA's CPU backend fuses otherwise than the GPU's (its `ynn_fusion`s are its matrix
    kernels), so these counts show where the kernels lie, not a GPU's totals. The minibatch step holds the
    encoder, the transition twice and the three heads one by one, forward and backward, and the optimiser on one
    flat vector. The segment's fresh states are made in one batched reset before the rollout's loop, whose keys
    come from the loop over steps before it (the key of each step split from the one before, as a step's own
    split would).
  kernels-cpu-ant-ppn-d2-step-resets.json: |
    The same count, same machine and versions, by the code with the heads as one matmul and each step's fresh
    states made inside the rollout step: the one batched reset takes the rollout step from 3,713 kernels to
    2,824 (the first CPU PPN table), the reset's kernels counted once per segment instead of 32 times, less the
    keys' loop.
  kernels-cpu-ant-ppn-d2-separate-heads.json: |
    The same count, same machine and versions, with the three heads evaluated one by one (a matmul each, the
    reward's on [s, a]) and each step's fresh states made inside the rollout step: against the step-resets
    count, which differs only in the heads' one matmul, that matmul saved the difference in the minibatch step,
    ten epochs of 32 over.
  kernels-cpu-ant-ppn-d2-per-array.json: |
    The same count, same machine and versions, with the optimiser run on each parameter array (optax's chain
    without `optax.flatten`, the grad-norm metric summed per array) and the heads one by one: against the count
    with the heads one by one, the flat vector saves the difference in the minibatch step, ten epochs of 32 over.
  learning-check-heads.json: |
    The heads as one matmul (since removed: the mechanisms' table) change results in float rounding. Whether that
    moves what PPN d=2 learns: 5 seeds per side on two tasks, trained by the code with the one matmul and by the
    code before it (`python bench/learning_check.py` pairs the run directories; Welch's p between the sides).
  learning-check-resets.json: |
    The batched reset changes results only in float rounding (tested against a reset per step). Whether that
    moves what PPN d=2 learns: 5 seeds on two tasks with the one batched reset, against the same command's runs of
    the code before it (those of the heads' check with one matmul). Every seed's final and evaluation return came
    out the same.
  kernels-cpu-ant-ppo2.json: |
    The same for PPO2: its minibatch step evaluates the policy and value heads on one state per sample, without
    the transition.
  kernels-cpu-gym-Hopper-v4-newton4-ppo2.json: |
    `python bench/kernels.py --task gym/Hopper-v4:newton4 --algo ppo2 --seeds 1 --num_envs 15 --out bench/results`
    on a 2-core CPU (mujoco-mjx 4.2.0): where one env step of Gymnasium's hopper goes. The rollout step's loop of
    4 is the task's frame skip, four physics steps, and each holds four data-dependent loops, the constraint
    solver of each of RK4's four stages; every pass of such a loop is one solver iteration, about 220 kernels
    (`:newton4` stops it after at most 4). Up to 4 x 4 x 4 solver iterations then come on top of the step's
    counted kernels, each waiting on the one before whatever the number of envs, which is why one step's
    latency, not the batch, bounds this task: fewer kernels per solver iteration, fewer iterations, or loops
    that stay on the device are the levers.
  kernels-cpu-halfcheetah-ppn-d2.json: |
    `python bench/kernels.py --task halfcheetah --algo ppn --depth 2 --seeds 15 --out bench/results` on a 2-core
    CPU (mujoco-mjx 4.2.0): where one env step of the study's slowest tasks goes. brax's ant and humanoid set
    MuJoCo's solver to one iteration of at most 4 line-search steps; brax's halfcheetah, hopper, walker2d and
    swimmer keep their models' options, up to 4 solver iterations (the data-dependent loop in each physics step)
    of MuJoCo's default 50 line-search steps, which MJX runs as a loop of fixed length 50; vmapped over the envs,
    every pass runs, its result kept only while an env's search goes on. So each solver iteration counts about
    1,820 kernels, 1,750 of them the line search's, and one env step up to 5 physics steps x 4 iterations of them
    on top of its counted kernels, against ant's whole step of 2,824 (the CPU PPN table).
  cpu-line-search.json: |
    `python bench/line_search.py --num_envs 64 --calls 3 --out bench/results` on a 2-core CPU (jax 0.10.2,
    mujoco-mjx 4.2.0), by the code of commit cd33da3: each task's raw env step with MJX's line search as it is, a
    loop of fixed length vmapped over the envs, and as a while loop that stops once no env's search goes on. Every
    task's final observations come out bitwise equal. The four tasks whose models keep MuJoCo's 50 line-search
    steps step faster by the ratio column; humanoid and ant, whose line search brax cuts to 4 steps, only a little.
  h100-line-search.json: |
    `python bench/line_search.py` on one H100 (jax 0.11.2, mujoco-mjx 3.17.0), by the code of commit cd33da3: the
    same two sides at the study's 2,880 envs. The card gains less than the CPU, and on the card each pass of the
    while loop waits for its condition to reach the host before the next is launched, which the fixed loop's
    passes do not. Of the four tasks with 50 line-search steps, hopper is level; humanoid and ant, with 4, step
    slower. On the card the two programs' final observations differ in float rounding for four tasks: XLA
    compiles the while loop's body otherwise than the scan's.
  kernels-cpu-hopper-ppn-d2.json: |
    The same count for hopper, same machine and versions: 4 physics steps per env step, each with the same
    solver loop (up to 4 iterations of about 1,820 kernels).
  kernels-cpu-walker2d-ppn-d2.json: |
    The same count for walker2d, same machine and versions: its model's solver options are hopper's.
  kernels-cpu-swimmer-ppn-d2.json: |
    The same count for swimmer (brax's model stepped by MJX), same machine and versions: 4 physics steps per env
    step, each with the same solver loop, up to 8 iterations (its model's option).
  gym-model-changes.json: |
    `python bench/gym_tasks.py --measure model_changes --tasks Ant-v4 --steps 300` on a CPU: Ant-v4's model in MJX
    and in MuJoCo, both in float64, one MJX step from each MuJoCo state along a MuJoCo trajectory. With the joint
    limits off in both, the two agree to float64 rounding, contact steps and RK4 included: MJX's treatment of the
    limit constraints is where Ant parts from Gymnasium, not float32 rounding. The Euler rows show a second, smaller
    difference on contact steps under Euler integration, which Gymnasium's Ant (RK4) does not use.
  gym-agreement.json: |
    `python bench/gym_tasks.py --measure agreement` on a CPU: MJX in float32 against MuJoCo in float64. Read each
    variant against its task's first row: `newton4` leaves most tasks where they were (its iteration cap binds only
    where several contacts meet), while `newton4_euler`, trading RK4 for Euler, moves every task whose model
    integrates by RK4 (all but HalfCheetah) and parts its trajectories within a few steps.
  h200-gym-speed-15-envs.json: |
    `python bench/gym_tasks.py --measure speed --tasks Hopper-v4 --variants newton4 --num_envs 15 --tag 15-envs`: one step of 15
    envs, the size of one agent's batch in the Gymnasium baseline's layout, whose latency its training waits on.
  h200-gym-speed-15-envs-cmdbuf.json: |
    The same command with `--tag 15-envs-cmdbuf`, in the next process on the same machine, under
    `XLA_FLAGS=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL`: the constraint solver's while loops run as
    command buffers on the card.
  h200-gym-speed.json: |
    `python bench/gym_tasks.py --measure speed --steps 20 --calls 1 --variants faithful newton4`: each task with
    its model's own options ("faithful") and as its `:newton4` variant, which the Gymnasium baseline trains, beside
    brax's port (`newton4_euler` was not measured in this run). With Newton's method stopped after 4 iterations,
    hopper steps as fast as brax's port, halfcheetah faster, walker2d, swimmer and inverted_pendulum within a
    small factor; inverted_double_pendulum, ant and humanoid stay several to more than ten times slower than
    their ports, which brax reduced for MJX (contact pairs, solver settings) where these models keep Gymnasium's.
    Their baselines are the costly ones to train. Compile times are those of 24 programs compiled at once.
  h100-ant-throughput.json: |
    `python bench/throughput.py --task ant --setting throughput --depths 2 10 --scanned_depths 2 10`. The file
    keeps the layout of a version whose default ran the depth rollout as a loop: `ppn_sps` holds the loop's figures
    (`ppn_unroll_depth: false`) and `ppn_unrolled_sps` those of straight-line code (`unroll_depth`, now the
    default). brax's PPO ran at the same num_envs, unroll length, minibatches, epochs, learning rate, clipping, GAE
    and observation normalisation, one seed, with separate 128 x 128 policy and value MLPs; its auto-reset restarts
    an ended env from that env's first state, cheaper than our fresh state.
  h200-ant-paper.json: |
    `python bench/throughput.py --task ant --setting paper`. brax's PPO trains one seed, so here it steps 64 envs
    where our program steps 960: its row says what one brax PPO run of the paper's size does, not how the two
    trainers compare at equal work.
  h100-ant-paper-run.json: |
    `python bench/paper_run.py --task ant`: the paper's study (15 seeds x 1M steps, PPN d=2, the final evaluation
    of 10 episodes per seed) as one `train.py` command from an empty compilation cache, then a 20,480-step start
    of the same program from the cache it left.
  h200-ant-paper-run.json: |
    `python bench/paper_run.py --task ant` on an H200, with the flat optimiser, the heads as one matmul and the
    batched reset, right before the step-resets pair on the same machine.
  h200-ant-paper-run-step-resets.json: |
    The same pair, same machine, right after, by the code with each step's fresh states made inside the rollout
    step: the batched reset's fewer kernels (the two H200 PPN counts) shorten training by the difference of the
    two fresh rows' train s, less than the kernels' share, since the reset's kernels are cheaper than the
    iteration's average.
  h200-ant-paper-run-in-turn.json: |
    `python bench/paper_run.py --task ant --in_turn --tag in-turn` on an H200, with the flat optimiser and the
    heads as one matmul: the fresh and cached starts as above, then a third start, fresh from an empty cache of its
    own, with the final evaluation compiled after training instead of on a thread beside it (the mechanisms'
    table). The evaluation returns differ between the two fresh starts because the GPU's scatters and reductions
    do not sum in a fixed order.
  h100-ant-paper-run-cmdbuf.json: |
    The same pair under XLA's command buffers, right after the plain pair on the same machine (the mechanisms' table).
  h100-ant-scaling.json: |
    `python bench/scaling.py --task ant --num_envs 64 256 1024 4096 16384 --seeds 1 4 16 64 --iterations 2
    --calls 1`, all 21 programs compiled before any was timed. Steps per second grow almost in proportion to the
    work up to about a thousand envs, where one agent's small kernels leave most of the card idle, then bend as
    the card fills. Vmapped seeds buy the same as more envs of one agent: 16 seeds of 64 envs run as fast as one
    agent of 1024 and 64 seeds as fast as one of 4096, which is why the paper's 15-seed study takes about the
    wall time of one seed. The training share of the simulator's speed (the ratio columns) stays near one level
    at every size, PPO2's rising a little at the largest: the update grows with the batch as the rollout does,
    and PPN d=2 keeps a steady fraction of PPO2's speed.
  h200-ant-throughput-with-brax.json: |
    `python bench/throughput.py --task ant --setting throughput --depths 2 --scanned_depths --gathered_depths
    --bfloat16_depths --without ppo2_1_epoch ppo2_index_gather ppo2_bfloat16 ppo2_segment_resets` on an H200, with
    the flat optimiser, the heads as one matmul and the batched reset: the raw simulator, PPO2, PPN d=2 and
    brax's PPO (set up as in the H100 run) in one process.
  h200-ant-throughput.json: |
    `python bench/throughput.py --task ant --setting throughput`; brax's PPO was not measured in this run.
  h100-ant-heads-4096x1.json: |
    `python bench/heads_check.py --num_envs 4096 --seeds 1` of commit 5a3a167 on an H100 (the script went with
    the one matmul): ant, PPN d=2 in the throughput setting, the heads as one matmul against the same parameters'
    heads one by one, both compiled in one process and timed in turn, three rounds each (the median shown).
    The heads one by one are faster by more than a quarter.
  h100-ant-heads-64x15.json: |
    The same on the same machine right after, at the paper's 64 envs x 15 seeds: the one matmul's fewer
    kernels gain a few percent here.
  h100-baseline-sweep.json: |
    `python bench/study_run.py configs/sweeps/baseline.yaml --tasks TASK` on an H100, one task at a time, each
    part a `python -m ppn_jax.sweep` process from an empty cache: hopper and walker2d by the code of commit
    5a3a167 (the heads as one matmul, 1.03 of the heads one by one's speed at 64 envs x 15 seeds: the H100 heads
    tables), swimmer by the code with the heads one by one. Each task's three variants, 45 agents (15 for
    inverted_double_pendulum), train in one program; a part's wall time beyond its compile and training is the
    process start, the init program and the evaluations.
  kernels-NVIDIA_H100_80GB_HBM3-ant-ppn-d2-one-matmul.json: |
    `python bench/kernels.py --task ant --algo ppn --depth 2 --seeds 15` on an H100 (jax 0.11.2, mujoco-mjx
    3.17.0) by the code with the heads as one matmul (commit 5a3a167): one kernel fewer per minibatch step than
    the H200's count of the same code, 78.
  kernels-NVIDIA_H100_80GB_HBM3-ant-ppn-d2-summed-metrics.json: |
    The same count, same machine, by the code of commit 2e72b26, which summed the update's metrics in the loops'
    carries: 73 kernels per minibatch step against 78, 59,827 per iteration against 61,437.
levers: |
  ## Mechanisms and what each measured

  Each mechanism below was measured against the same run without it, on one machine; the tables above hold the
  GPU figures. Opt-in ones change results or their cost, and are off by default.

  | mechanism | how to use it | measured | default |
  | --- | --- | --- | --- |
  | a fresh reset state once per segment instead of at every step | `reset_states: per_segment` | H100 throughput table, the per-segment row against PPO2; not exact: its 1M-step check (`configs/sweeps/reset_states.yaml`, 5 seeds) finds PPN d=2 level on hopper, walker2d and the pendulums, and PPO2 behind on hopper and walker2d | off |
  | the loss's depth rollout as straight-line code | `unroll_depth` | H100 throughput table, the unrolled rows against the loop rows; compile time did not grow with depth | on |
  | minibatches gathered by index instead of a permuted copy of the batch per epoch | `minibatch_gather: index` | the "gathered by index" rows: the same values reach the loss (tested); it matters only where the batch nearly fills the card's memory | off |
  | XLA's command buffers over the loops | `XLA_FLAGS=--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL` | the two H100 paper-run tables, one process pair: training within a few percent of the plain run's, so each minibatch step waits on the one before, not on kernel launches; gym/Hopper-v4:newton4's step at 15 envs, the two 15-env tables on an H200: a few percent shorter, so the solver's loops are held by their kernels, not their host round trips | off |
  | bfloat16 layers (parameters, gradients and losses stay float32) | `network_dtype: bfloat16` | the "bfloat16 layers" rows; each layer rounds to about 0.4% (outputs within a few percent of float32's, a toy run still learns: tested) | off |
  | the optimiser on one flat vector of every parameter (`optax.flatten`), the grad-norm metric read off the same vector | always | kernels of ant, PPN d=2 on a 2-core CPU, `python bench/kernels.py --task ant --algo ppn --depth 2 --seeds 15`: the two CPU PPN tables, flat against per parameter array; on an H200 with the heads' one matmul together (the H200 PPN tables). Not timed apart on a card. Not bitwise: the norm sums in another order, so results differ in float rounding (the exactness tests pass unchanged) | always |
  | the policy, value and reward heads as one matmul (their kernels side by side, zeros where the action meets the policy and value columns) | removed: the heads are evaluated one by one | it took kernels off the minibatch step (the CPU PPN tables, one matmul against heads one by one; on an H200 with the flat optimiser together, the H200 PPN tables), but timed on an H100 against the heads one by one in one process (`bench/heads_check.py` of commit 5a3a167: the two H100 heads tables) it ran PPN d=2 at 1.03 of their speed in the paper setting, below the tenth of the paper run that a mechanism kept for speed must save, and at 0.77 in the throughput setting | off |
  | the update's metrics summed in the minibatch and epoch loops' carries instead of stacked per step and averaged after | not kept | kernels of ant, PPN d=2 on an H100 by the code of commit 2e72b26 against the same count of the code before it: the two H100 count tables, 78 against 73 kernels per minibatch step and 61,437 against 59,827 per iteration (2.6%), well below that bar; the same parameters and metrics, bitwise, on a CPU | off |
  | a sweep's next program compiled into the compilation cache on a thread while one trains (`runner.compile_ahead`) | on an accelerator, in a one-process sweep without `--minutes` | not yet timed on a card (the H100 sweep table's parts, one task each, predate it, and a part of one task has nothing to compile ahead); a test checks that the next start then compiles nothing new. What it can save: each later program's compile, 53.1 s for hopper and 68.2 s for walker2d in that table | always |
  | MJX's line search as a while loop that stops once no env's search goes on, for MJX's loop of fixed length (`bench/line_search.py`) | not kept | the H100 line-search table, at the study's 2,880 envs: faster on three of the four tasks whose models keep MuJoCo's 50 line-search steps (their env steps hold most of the study), level on hopper, slower on humanoid and ant (4 steps), and not bitwise on the card; the CPU line-search table: bitwise equal, and faster on those four tasks. It would patch a private MJX function for a small part of the study, none of the paper run (ant's line search is 4 steps) | off |
  | nothing compiled at a start but the run's programs (seeds become keys inside the programs, settings are numpy scalars) | always | the test suite checks that a sweep's start and resume compile only the init, the training chunk and the evaluations; a cached start of `python train.py --task ant --seeds 15 --total_steps 20480 --eval_episodes 0` on an H200 (jax 0.11.2): 37.4 s compile first, 5.3 s from the cache; on a 2-core CPU (jax 0.10.2), `python train.py --task ant --seeds 15 --total_steps 2048 --iterations_per_chunk 1 --eval_episodes 0` twice: 50.1 s, then 1.8 s | always |
  | one program for every run length (`total_steps` is a program argument) | always | 2-core CPU (jax 0.10.2), `python train.py --task inverted_pendulum --seeds 2 --num_envs 16 --num_minibatches 4 --iterations_per_chunk 2 --eval_episodes 0 --total_steps 4096`, then a resume to 8192 and a new run of 12288: compiled in 65.5, 56.9 and 50.5 s before, 71.0, 3.7 and 3.1 s after | always |
  | every step's fresh states (`reset_states: every_step`) made in one batched reset before the rollout's loop, from the keys each step would split | always; unroll_length x num_envs states held in memory | kernels of ant, PPN d=2 on a 2-core CPU and on an H200: the CPU and the H200 PPN tables, one batched reset against a reset per step; timed on an H200, `python bench/paper_run.py --task ant` by the code with and without it on one machine: the two H200 paper-run tables (a few percent of training). Not bitwise: XLA fuses a batched reset with its consumers otherwise, so results differ in float rounding (tested against a reset per step); a 5-seed check on two tasks: its learning-check table | always |
  | the final evaluation's program compiled while the chunks train | always | 2-core CPU, `python -m ppn_jax --task ant --seeds 15 --total_steps 20480 --iterations_per_chunk 1 --eval_episodes 10`, fresh caches, alternating: 140.8 and 138.3 s wall without, 131.4 and 126.4 s with, the same evaluation return; on the H100 paper run the fresh start's evaluation (1.8 s) took no longer than the cached start's (2.9 s); on an H200, `python bench/paper_run.py --task ant --in_turn --tag in-turn`: the fresh start 141.9 s with it, 157.7 s without (10.0% of that run), at the bar a mechanism kept for speed must reach | always |

  A start compiles the init program before the training program, not beside it on a thread: on the H100 paper
  run (the plain table, measured with that thread) the init program's XLA compile took 18.2 s of the fresh
  start's 174.6 s wall, so the thread saved at most 18.2 s of 192.8 (9.4%), less than the tenth of the default
  paper-setting run that a mechanism kept only for speed must save.

many_gpus: |
  ## Many GPUs

  Not measured yet. The scaling run is `python bench/throughput.py --task ant --setting paper` with
  `--num_devices 1`, 2 and 4 on an N-GPU host, reporting `sps_n / (n * sps_1)`; the code it needs (`parallel` in the
  config) is tested on four CPU devices.
