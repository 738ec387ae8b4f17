"""The benchmark scripts still run (tiny sizes on the toy task), and the benchmarks page is theirs."""

import json
import os
import subprocess
import sys

import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_throughput_benchmark_runs_and_writes_its_json(tmp_path):
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench/throughput.py"), "--task", "toy_balance", "--setting", "paper",
         "--num_envs", "8", "--seeds", "2", "--calls", "1", "--iterations", "1", "--num_minibatches", "4",
         "--epochs", "1", "--depths", "2", "--scanned_depths", "--gathered_depths", "2", "--bfloat16_depths",
         "--without", "ppo2_1_epoch", "ppo2_segment_resets", "ppo2_index_gather", "ppo2_bfloat16", "--no_brax",
         "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (path,) = tmp_path.glob("*-toy_balance-paper.json")
    report = json.loads(path.read_text())
    for field in ("card", "jax_version", "task", "setting", "num_envs", "unroll_length", "seeds", "raw_env_sps",
                  "ppo2_sps", "ppn_sps", "brax_ppo_sps", "compile_s", "peak_gpu_mem_bytes"):
        assert field in report
    assert set(report["ppn_sps"]) == {"2"} and report["ppn_scanned_sps"] == {} and report["ppo2_sps"] > 0
    assert set(report["ppn_index_gather_sps"]) == {"2"} and report["ppo2_index_gather_sps"] is None
    assert report["ppn_bfloat16_sps"] == {} and report["ppo2_bfloat16_sps"] is None
    assert report["ppo2_1_epoch_sps"] is None and "ppo2, 1 epoch" not in result.stdout
    assert "ppn d=2" in result.stdout


@pytest.mark.slow  # two MJX programs: minutes of compiling on a CPU
def test_gym_speed_benchmark_runs_and_writes_its_json(tmp_path):
    pytest.importorskip("gymnasium")
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench/gym_tasks.py"), "--measure", "speed", "--tasks",
         "InvertedPendulum-v4", "--variants", "newton4", "--num_envs", "4", "--steps", "2", "--calls", "1", "--tag",
         "small", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (path,) = tmp_path.glob("*-gym-speed-small.json")
    report = json.loads(path.read_text())
    assert report["kind"] == "gym_speed" and report["num_envs"] == 4 and "xla_flags" in report
    assert set(report["sps"]) == {"InvertedPendulum-v4:newton4", "InvertedPendulum-v4:brax"}
    assert "InvertedPendulum-v4" in result.stdout


def test_learning_runs_prints_a_table(tmp_path):
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench/learning_runs.py"), "--out", str(tmp_path), "--total_steps",
         "1024", "--seeds", "2", "--eval_episodes", "2", "--configs",
         os.path.join(ROOT, "configs/toy_balance_ppn_d2.yaml"), "--iterations_per_chunk", "2"],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert result.returncode == 0, result.stdout + result.stderr[-3000:]
    assert "toy_balance_ppn_d2" in result.stdout and "FAILED" not in result.stdout


def test_the_benchmarks_page_is_computed_from_the_committed_results():
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import report

    with open(os.path.join(ROOT, "bench", "results", "h100-ant-throughput.json")) as f:
        result = json.load(f)
    with open(os.path.join(ROOT, "bench", "report.yaml")) as f:
        words = yaml.safe_load(f)
    details = report.render(os.path.join(ROOT, "bench", "results"), words)
    ratio = result["ppo2_sps"] / result["brax_ppo_sps"]
    assert f"| ppo2 | {result['ppo2_sps']:,.0f} | " in details and f" | {ratio:.2f} | " in details
    short = report.render_cards(report.load_results(os.path.join(ROOT, "bench", "results")), words["cards"])
    assert f"ppo2 {result['ppo2_sps']:,.0f}" in short and f"ppo2 / brax PPO {ratio:.2f}" in short
    assert "\n## NVIDIA H100 80GB HBM3\n" in short and "\n## CPU\n" in short  # one table per machine
    for name, page in (("benchmarks.md", short), ("benchmarks-details.md", details)):
        with open(os.path.join(ROOT, "docs", name)) as f:
            assert f.read() == page  # the committed pages are what the script writes


def test_the_short_page_gives_each_result_its_headline_row_under_its_card():
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import cards

    kernels = {"kind": "kernels", "card": "NVIDIA H200", "task": "ant", "algo": "ppn", "depth": 2, "seeds": 15,
               "num_envs": 64, "kernels_per_iteration": 66834, "loops": [
                   {"role": "rollout step", "kernels_per_pass": 1275, "loops": []},
                   {"role": "epoch", "kernels_per_pass": 2563, "loops": [
                       {"role": "minibatch step", "kernels_per_pass": 79, "loops": []}]}]}
    paper = {"kind": "paper_run", "device_kind": "NVIDIA H200", "task": "ant", "algo": "ppn", "depth": 2, "seeds": 15,
             "starts": {"fresh": {"env_steps": 1003520, "wall_s": 141.93, "compile_s": 46.64, "train_s": 78.88,
                                  "eval_s": 1.66}}}
    paper_setting = {"device_kind": "cpu", "task": "ant", "setting": "paper", "num_envs": 64, "unroll_length": 32,
                     "seeds": 15, "ppo2_sps": 3000.0, "ppn_unrolled_sps": {"2": 1500.0}, "brax_ppo_sps": 100.0}
    page = cards.render_cards([("k.json", kernels), ("p.json", paper), ("t.json", paper_setting)], {"intro": "Hello."})
    assert page.index("## NVIDIA H200") < page.index("## CPU")  # cards in order of first appearance
    assert ("| kernels of ant, ppn d=2 (15 seeds x 64 envs) | rollout step 1,275; epoch 2,563; minibatch step 79; "
            "iteration 66,834 | [k.json](../bench/results/k.json) |") in page
    assert "fresh start (1,003,520 steps per seed) | wall 141.9 s: compile 46.6, training 78.9, evaluation 1.7" in page
    assert "ppn d=2 / ppo2 0.50" in page
    assert "/ brax PPO" not in page  # brax's one seed against our 15 is no ratio of equal work


def test_the_scaling_section_and_figure_come_from_the_result(tmp_path):
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import report

    line = {"64": 1000.0, "256": 3000.0}
    result = {"kind": "scaling", "card": "h200", "device_kind": "NVIDIA H200", "jax_version": "0.11.2", "task": "ant",
              "unroll_length": 32, "num_minibatches": 32, "epochs": 10, "per_seed_envs": 64,
              "sps": {"envs": {"raw": line, "ppo2": {"64": 500.0, "256": 1200.0}, "ppn_d2": {"64": 250.0}},
                      "seeds": {"raw": {"1": 1000.0}, "ppo2": {"1": 400.0}, "ppn_d2": {"1": 100.0}}}}
    title, rows = report.scaling(result)
    assert "NVIDIA H200: ant, cost against work" in title
    assert "| 256 | 3,000 | 1,200 |  | 0.40 |  |" in rows  # a point not measured stays empty
    assert "| 1 | 1,000 | 400 | 100 | 0.40 | 0.10 |" in rows
    report.draw_scaling(result, str(tmp_path / "scaling.png"))
    assert (tmp_path / "scaling.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_paper_run_times_a_fresh_and_a_cached_start_and_one_with_the_evaluation_compiled_in_turn(tmp_path):
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench/paper_run.py"), "--task", "toy_balance", "--seeds", "2",
         "--total_steps", "1024", "--cached_steps", "1024", "--eval_episodes", "1", "--in_turn", "--out",
         str(tmp_path), "--",
         "--num_envs", "8", "--num_minibatches", "4", "--iterations_per_chunk", "2"],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
        env={**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=1"},
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (path,) = tmp_path.glob("*-toy_balance-paper-run.json")
    report = json.loads(path.read_text())
    fresh, cached = report["starts"]["fresh"], report["starts"]["cached"]
    assert report["kind"] == "paper_run" and report["seeds"] == 2
    # the user's flags, not the CPU scheduler flag that importing ppn_jax adds
    assert report["xla_flags"] == "--xla_force_host_platform_device_count=1"
    assert fresh["wall_s"] > fresh["compile_s"] > cached["compile_s"]  # the second start reads the first's cache
    assert set(fresh["compile_parts_s"]) >= {"task", "init", "trace", "xla"}
    assert "--compilation_cache FOLDER/cache" in fresh["command"] and fresh["command"].startswith("python train.py")
    assert "| fresh |" in result.stdout and "| cached |" in result.stdout
    in_turn = report["starts"]["fresh_in_turn"]  # from an empty cache of its own
    assert in_turn["command"].startswith("python bench/in_turn.py train.py")
    assert in_turn["wall_s"] > in_turn["compile_s"] > 0
    assert in_turn["eval_mean_return"] is not None
    assert "compiling the evaluation beside training saves" in result.stdout


def test_the_goals_table_computes_each_figure_from_the_file_it_names():
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import report

    throughput = {"raw_env_sps": 2e6, "ppo2_sps": 1e6, "ppo2_1_epoch_sps": 1.25e6, "epochs": 10}
    run = {"starts": {"fresh": {"wall_s": 100.0}}}
    count = {"loops": [{"role": "epoch", "kernels_per_pass": 900, "loops": [
        {"role": "minibatch step", "kernels_per_pass": 79, "loops": []}]}]}
    rows = [{"what": "ppo2 / raw", "file": "t.json", "of": "ppo2_sps", "over": "raw_env_sps", "goal": {"at_least": 0.8},
             "why": "the\n  updates"},
            {"what": "free rollout", "file": "t.json", "of": "split.ceiling_without_rollout",
             "goal": {"at_least": 0.8}},
            {"what": "wall", "file": "r.json", "of": "starts.fresh.wall_s", "unit": " s", "digits": 0,
             "goal": {"at_most": 60}},
            {"what": "minibatch", "file": "k.json", "of": "loop.minibatch step", "digits": 0,
             "goal": {"at_most": 40}},
            {"what": "cached", "file": "missing.json", "of": "starts.cached.compile_s", "goal": {"at_most": 3}}]
    out = report.goals({"t.json": throughput, "r.json": run, "k.json": count}, rows)
    # updates: (1.0 - 0.8) us x 10/9 per sample; simulator 0.5 us: 0.5 / (0.5 + 0.222) = 0.69
    assert "| ppo2 / raw | t.json | 0.50 | >= 0.8 | no |" in out
    assert "| free rollout | t.json | 0.69 | >= 0.8 | no |" in out
    assert "| wall | r.json | 100 s | <= 60 s | no |" in out
    assert "| minibatch | k.json | 79 | <= 40 | no |" in out  # a loop found inside another
    assert "| cached | missing.json | not measured | <= 3 |  |" in out
    assert "- *ppo2 / raw*: the updates" in out


def test_the_model_changes_benchmark_compares_mjx_with_mujoco_per_change(tmp_path):
    pytest.importorskip("gymnasium")
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench/gym_tasks.py"), "--measure", "model_changes", "--tasks",
         "InvertedPendulum-v4", "--steps", "3", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((tmp_path / "gym-model-changes.json").read_text())
    assert report["kind"] == "gym_model_changes" and report["task"] == "InvertedPendulum-v4"
    assert set(report["changes"]) == {"as it is", "joint limits off", "Euler in place of RK4", "contact margins 0",
                                      "joint limits off, Euler"}
    assert all(0.0 <= row["parted"] <= 1.0 for row in report["changes"].values())


HLO = """HloModule toy
%fused_add (p: f32[4]) -> f32[4] {
  %p = f32[4]{0} parameter(0)
  ROOT %a = f32[4]{0} add(%p, %p)
}
%inner_body (t: (s32[], f32[4])) -> (s32[], f32[4]) {
  %t = (s32[], f32[4]{0}) parameter(0)
  %x = f32[4]{0} get-tuple-element(%t), index=1
  %add_fusion.3 = f32[4]{0} fusion(%x), kind=kLoop, calls=%fused_add
  %gemm.1 = f32[4]{0} custom-call(%add_fusion.3), custom_call_target="__cublas$gemm"
  ROOT %r = (s32[], f32[4]{0}) tuple(%x, %gemm.1)
}
%branch_big (b: f32[4]) -> f32[4] {
  %b = f32[4]{0} parameter(0)
  %copy.1 = f32[4]{0} copy(%b)
  ROOT %copy.2 = f32[4]{0} copy(%copy.1)
}
%branch_small (b: f32[4]) -> f32[4] {
  ROOT %b = f32[4]{0} parameter(0)
}
%outer_body (t: (s32[], f32[4])) -> (s32[], f32[4]) {
  %t = (s32[], f32[4]{0}) parameter(0)
  %inner = (s32[], f32[4]{0}) while(%t), condition=%c, body=%inner_body, backend_config={"known_trip_count":{"n":"3"}}
  %solver = (s32[], f32[4]{0}) while(%t), condition=%c, body=%inner_body
  %x = f32[4]{0} get-tuple-element(%inner), index=1
  %k = f32[4]{0} conditional(%p, %x, %x), branch_computations={%branch_big, %branch_small}
  %add_fusion.7 = f32[4]{0} fusion(%k), kind=kLoop, calls=%fused_add
  ROOT %r = (s32[], f32[4]{0}) tuple(%x, %add_fusion.7)
}
ENTRY %main (a: (s32[], f32[4])) -> (s32[], f32[4]) {
  %a = (s32[], f32[4]{0}) parameter(0)
  %sort.1 = f32[4]{0} sort(%a), dimensions={0}
  ROOT %w = (s32[], f32[4]{0}) while(%a), condition=%c, body=%outer_body, backend_config={"known_trip_count":{"n":"5"}}
}
"""


def _kernels_module():
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    try:
        import kernels
    finally:
        sys.path.pop(0)
    return kernels


def test_kernel_counts_of_a_hand_written_module():
    """Fusions and library calls count once each, conditionals their largest branch, inner loops their trip count
    times their body, and a loop of unknown trip count is listed but left out of the totals."""
    kernels = _kernels_module()
    config = kernels.Config(task="toy_balance", unroll_length=5, num_epochs=7, num_minibatches=9)
    counts = kernels.count(HLO, config)
    (outer,) = counts["loops"]
    assert outer["role"] == "rollout step" and outer["trip_count"] == 5
    assert outer["kernels_in_body"] == 3  # two copies of the larger branch, one fusion
    inner, solver = outer["loops"]
    assert (inner["trip_count"], inner["kernels_per_pass"]) == (3, 2)
    assert solver["trip_count"] is None and solver["role"] == "data-dependent loop"
    assert dict(inner["top_ops"]) == {"add_fusion": 1, "custom-call __cublas$gemm": 1}
    assert outer["kernels_per_pass"] == 3 + 3 * 2
    assert counts["kernels_outside_loops"] == 1 and counts["kernels_per_iteration"] == 1 + 5 * 9


def test_kernel_counts_find_the_training_loops():
    kernels = _kernels_module()
    config = kernels.Config(task="toy_balance", algo="ppn", depth=2, seeds=2, num_envs=8, num_minibatches=4)
    counts = kernels.count(kernels.iteration_hlo(config), config)
    roles = {loop["role"]: loop for loop in counts["loops"]}
    assert roles["rollout step"]["trip_count"] == config.unroll_length
    epoch = roles["epoch"]
    (minibatch,) = [inner for inner in epoch["loops"] if inner["role"] == "minibatch step"]
    assert epoch["trip_count"] == config.num_epochs and minibatch["trip_count"] == config.num_minibatches
    assert 0 < minibatch["kernels_per_pass"] < epoch["kernels_per_pass"] < counts["kernels_per_iteration"]


def test_cleanrl_logs_become_a_result_with_our_final_return(tmp_path):
    """The final return of a CleanRL log is ours: the mean of the episodes that end in the last 10 iterations."""
    log = tmp_path / "seed1.log"
    # 1000-step episodes, 2048 samples per iteration, 20 iterations: the last 10 iterations hold steps 20481-40960
    log.write_text("".join(f"global_step={1000 * k}, episodic_return={float(k)}\nSPS: 1\n" for k in range(1, 41)))
    out = tmp_path / "result.json"
    args = ["--task", "gym/Swimmer-v4", "--logs", str(log), "--total_steps", "40960", "--command", "cleanrl ...",
            "--out", str(out)]
    result = subprocess.run([sys.executable, os.path.join(ROOT, "bench/cleanrl_result.py"), *args],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    saved = json.loads(out.read_text())
    assert saved["final_return_by_seed"] == {"0": sum(range(21, 41)) / 20}
    assert saved["curves"]["0"]["env_steps"][:2] == [2048, 4096] and saved["source"]["command"] == "cleanrl ..."


def test_a_learning_check_pairs_two_runs_and_its_table_computes_welch_p(tmp_path):
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import learning_check
    import report

    from ppn_jax.analysis import welch_p

    returns = {"after": [100.0, 120.0, 110.0], "before": [90.0, 130.0, 95.0]}
    for side, values in returns.items():
        (tmp_path / side).mkdir()
        (tmp_path / side / "summary.json").write_text(json.dumps({
            "task": "hopper", "seeds": 3, "env_steps": 6144, "final_return_by_seed": dict(enumerate(values)),
            "eval_return_by_seed": dict(enumerate(values)), "device_kind": "cpu", "versions": {"jax": "x"}}))
    out = tmp_path / "check.json"
    args = ["--lever", "a lever", "--labels", "new", "old", "--command", "python train.py ...", "--out", str(out)]
    assert learning_check.main([*args, str(tmp_path / "after"), str(tmp_path / "before")]) == 0
    title, rows = report.learning_check(json.loads(out.read_text()))
    p = f"{welch_p(returns['after'], returns['before']):.2f}"
    assert title == "## Learning check: a lever"
    sides = f"110.0 +- 8.2 | 105.0 +- 17.8 | {p}"
    assert rows[2] == f"| hopper | 3 x 6,144 | {sides} | {sides} |"
    (tmp_path / "before" / "summary.json").write_text(json.dumps({"task": "walker2d", "seeds": 3, "env_steps": 6144}))
    with pytest.raises(SystemExit, match="differ in task"):
        learning_check.main([*args, str(tmp_path / "after"), str(tmp_path / "before")])


def test_study_run_times_a_sweep_and_its_parts_sum_once_every_task_is_timed(tmp_path):
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench/study_run.py"), "configs/sweeps/smoke.yaml", "--tasks",
         "toy_balance", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((tmp_path / "cpu-smoke-sweep.json").read_text())
    (part,) = report["parts"]
    assert report["kind"] == "study_run" and report["tasks"] == ["toy_balance"] and report["tasks_left"] == []
    assert report["wall_s"] == part["wall_s"]
    assert part["command"] == ("python -m ppn_jax.sweep configs/sweeps/smoke.yaml --only toy_balance_ppo2 "
                               "toy_balance_ppn_d1 toy_balance_ppn_d2")
    row = part["by_task"]["toy_balance"]  # the three runs share one program, counted once
    assert row["programs"] == 1 and part["wall_s"] > row["compile_s"] + row["train_s"] > 0

    sys.path.insert(0, os.path.join(ROOT, "bench"))
    from cards import render_cards
    from report import study_run
    from study_run import merge

    assert "toy_balance" in "\n".join(study_run(report)[1])
    assert "the smoke sweep, wall time (1 of 1 tasks timed)" in render_cards([("cpu-smoke-sweep.json", report)], {})

    header = {k: report[k] for k in ("kind", "card", "device_kind", "jax_version", "versions", "sweep")}
    first = merge(None, {"tasks": ["a"], "wall_s": 10.0}, ["a", "b"], header)
    assert first["wall_s"] is None and first["tasks_left"] == ["b"]
    both = merge(first, {"tasks": ["b"], "wall_s": 5.0}, ["a", "b"], header)
    assert both["wall_s"] == 15.0 and both["tasks_left"] == []
    again = merge(both, {"tasks": ["a"], "wall_s": 7.0}, ["a", "b"], header)  # a task timed again: its part replaced
    assert again["wall_s"] == 12.0 and len(again["parts"]) == 2
    elsewhere = merge(both, {"tasks": ["a"], "wall_s": 7.0}, ["a", "b"], {**header, "device_kind": "other"})
    assert elsewhere["wall_s"] is None and len(elsewhere["parts"]) == 1  # another card's parts are not summed


def test_the_line_search_stopped_early_keeps_every_envs_result(tmp_path):
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    import jax
    import jax.numpy as jnp
    from line_search import solver, while_loop_to_the_last
    from report import line_search

    # A toy search per env: halve x until it is below the env's bound, at most 6 passes.
    def searched(loop, x, bound):
        return loop(lambda v: v > bound, lambda v: v / 2, x, 6)

    x, bound = jnp.array([1.0, 5.0, 300.0]), jnp.array([2.0, 1.0, 1.0])
    fixed = jax.vmap(lambda a, b: searched(solver._while_loop_scan, a, b))(x, bound)
    early = jax.vmap(lambda a, b: searched(while_loop_to_the_last, a, b))(x, bound)
    assert fixed.tolist() == early.tolist() == [1.0, 0.625, 300.0 / 64]

    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench/line_search.py"), "--tasks", "hopper", "--num_envs", "4", "--steps",
         "2", "--calls", "1", "--rounds", "1", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(next(tmp_path.glob("*-line-search.json")).read_text())
    row = report["tasks"]["hopper"]
    assert report["kind"] == "line_search" and row["ls_iterations"] == 50 and row["bitwise_equal"]
    assert row["programs_differ"]
    assert row["fixed_sps"] > 0 and row["early_stop_sps"] > 0
    assert "| hopper | 50 |" in "\n".join(line_search(report)[1])
