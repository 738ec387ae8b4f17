"""The sweep runner skips finished runs and resumes unfinished ones; the analysis computes the right numbers."""

import csv
import dataclasses
import importlib.util
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml
from scipy import stats

from ppn_jax import analysis, checkpoint, runlog, specs, sweep, tasks

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _page_writer():
    """results/report.py, the writer of this repository's results page (not part of the package)."""
    spec = importlib.util.spec_from_file_location("results_page", os.path.join(ROOT, "results", "report.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


report = _page_writer()


def write_spec(tmp_path):
    spec = {
        "name": "tiny", "results": str(tmp_path / "results"), "runs_dir": str(tmp_path / "runs"),
        "common": {"total_steps": 16 * 32 * 8, "seeds": 2, "num_envs": 16, "num_minibatches": 4,
                   "episode_length": 100, "iterations_per_chunk": 2, "checkpoint_every": 2},
        "tasks": ["toy_balance"], "variants": [{"algo": "ppo2"}, {"algo": "ppn", "depth": 2}],
        "ablation": {"modes": ["mpc", "trajectory", "repeat"], "episodes": 2},
    }
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    return str(path)


@pytest.mark.full  # four sweep commands of training, half a minute on 2 cores
def test_sweep_stops_in_time_resumes_and_skips_finished_runs(tmp_path, capsys, compiled_programs):
    spec_path = write_spec(tmp_path)
    spec, configs = specs.load_spec(spec_path)
    assert [c.run_name for c in configs] == ["toy_balance_ppo2", "toy_balance_ppn_d2"]
    assert sweep.program_groups(configs) == [configs]  # PPO2 and PPN d=2 of one task share one program
    assert sweep.program_groups(configs, share_programs=False) == [[c] for c in configs]
    with compiled_programs() as started:
        assert sweep.main([spec_path, "--minutes", "0.001"]) == 0  # the deadline passes while the program compiles
    out, err = capsys.readouterr()
    assert out.split()[-4:] == ["toy_balance_ppo2", "stopped", "toy_balance_ppn_d2", "stopped"]
    # One command resumes both in one program again; the runner's per-run `train.py --resume` hint would split them.
    assert f"python -m ppn_jax.sweep {spec_path} --only toy_balance_ppo2 toy_balance_ppn_d2" in err
    assert "train.py --resume" not in err
    run_dirs = [os.path.join(c.run_dir, c.run_name) for c in configs]
    assert [checkpoint.saved_iterations(d) for d in run_dirs] == [[2], [2]]

    with compiled_programs() as names:
        status = sweep.run_sweep(spec, configs)
    assert status == {"toy_balance_ppo2": "finished", "toy_balance_ppn_d2": "finished"}
    # Started and resumed together, the runs' states are joined, split and saved on the host: JAX compiles the init,
    # the training chunk and the evaluations, and no small program per leaf of the state (nor for keys or settings).
    programs = {"init", "laid_out", "one_seed"} | {"flat_fn", "call"}  # as traced; exported and compiled back
    assert started and set(started) <= programs, started
    assert names and set(names) <= programs, names
    assert checkpoint.saved_iterations(run_dirs[0])[-1] == 8
    with open(sweep.result_path(spec, configs[0])) as f:
        result = json.load(f)
    assert result["algo"] == "ppo2" and set(result["final_return_by_seed"]) == {"0", "1"}
    assert result["final_return_by_seed"] == result["summary"]["final_return_by_seed"]
    assert result["summary"]["shared_program_with"] == [run_dirs[1]]
    assert result["summary"]["trained_from_iteration"] == 2  # its train_s and sps cover iterations 3..8
    assert len(result["curves"]["0"]["env_steps"]) > 0
    with open(sweep.result_path(spec, configs[1])) as f:
        ablation = json.load(f)["ablation"]
    assert set(ablation) == {"mpc", "trajectory", "repeat"} and set(ablation["repeat"]) == {"0", "1"}
    tables = "\n".join(analysis.ablation_table(analysis.load_results(spec["results"])))
    assert "Transition ablation" in tables and "| toy_balance | PPN d=2 |" in tables

    assert sweep.run_sweep(spec, configs) == {"toy_balance_ppo2": "skipped", "toy_balance_ppn_d2": "skipped"}

    # A result written before its spec had an ablation gets one from the final checkpoint, if that is at hand.
    path = sweep.result_path(spec, configs[1])
    with open(path) as f:
        result = json.load(f)
    del result["ablation"]
    with open(path, "w") as f:
        json.dump(result, f)
    assert sweep.run_sweep(spec, configs) == {"toy_balance_ppo2": "skipped", "toy_balance_ppn_d2": "skipped"}
    with open(path) as f:
        assert json.load(f)["ablation"] == ablation  # the same evaluation keys, so the same returns
    # Killed after training but before its result was written (during the ablation, say): the result comes from
    # the run's summary.json, with no training or evaluation run again.
    with open(path) as f:
        whole = json.load(f)
    os.remove(path)
    assert sweep.finished_summary(configs[1]) == whole["summary"]
    assert sweep.run_sweep(spec, configs, minutes=0) == {"toy_balance_ppo2": "skipped", "toy_balance_ppn_d2": "stopped"}
    assert not os.path.exists(path)  # past the deadline: the ablation is left to the next sweep
    # The final returns come from the log, not from the summary (a summary written elsewhere may disagree).
    summary_path = os.path.join(run_dirs[1], "summary.json")
    runlog.write_json(summary_path, {**whole["summary"], "final_return_by_seed": {"0": -1.0, "1": -1.0},
                                     "mean_return": -1.0})
    assert sweep.run_sweep(spec, configs) == {"toy_balance_ppo2": "skipped", "toy_balance_ppn_d2": "finished"}
    with open(path) as f:
        assert json.load(f) == whole
    longer = dataclasses.replace(configs[1], total_steps=2 * configs[1].total_steps)
    assert sweep.finished_summary(longer) is None  # finished to a shorter length than the config asks now

    shutil.rmtree(run_dirs[1])
    with open(path, "w") as f:
        json.dump(result, f)
    assert not sweep.add_missing_ablation(spec, configs[1])


def test_a_diverging_run_fails_alone_and_its_program_mates_go_on(tmp_path):
    spec = {"name": "nan", "results": str(tmp_path / "results"), "runs_dir": str(tmp_path / "runs"),
            "common": {"total_steps": 16 * 32 * 4, "seeds": 1, "num_envs": 16, "num_minibatches": 4,
                       "episode_length": 100, "iterations_per_chunk": 2},
            "tasks": ["toy_balance"], "variants": [{"algo": "ppo2"}, {"algo": "ppn", "depth": 1, "alpha_v": 1e38}]}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    spec, configs = specs.load_spec(str(path))
    failed = "toy_balance_ppn_d1_av1e+38"
    assert sweep.run_sweep(spec, configs) == {"toy_balance_ppo2": "finished", failed: "failed"}
    marker = os.path.join(configs[1].run_dir, configs[1].run_name, sweep.FAILED_MARKER)
    with open(marker) as f:
        reason = f.read()
    assert f"{failed}: non-finite loss or parameters at iteration 1, seed 0" in reason
    # Its program mate was finite: it saved the iteration the program stopped at and went on from there.
    assert f"The other runs of its program ({os.path.join(configs[0].run_dir, configs[0].run_name)}) were finite " \
           "and saved iteration 2" in reason
    assert sweep.run_sweep(spec, configs) == {"toy_balance_ppo2": "skipped", failed: "failed"}
    rows = runlog.read_metrics(os.path.join(configs[0].run_dir, configs[0].run_name, "metrics.jsonl"))
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4]  # the failed attempt's first chunk is not kept twice
    assert sweep.main([str(path)]) == 1  # a sweep with a failed run does not end as a success
    # metrics.jsonl is strict JSON even where the loss was not finite: NaN and inf are null.
    with open(os.path.join(configs[1].run_dir, configs[1].run_name, "metrics.jsonl")) as f:
        rows = [json.loads(line, parse_constant=lambda name: pytest.fail(f"{name} in metrics.jsonl")) for line in f]
    assert rows[-1]["loss"] is None


def test_a_finished_run_is_checked_against_the_edited_spec(tmp_path, capsys):
    """A spec edited after its runs finished (a learning rate added): the sweep refuses before anything trains,
    naming the run, the field and both values, instead of skipping the run and training the others on new
    settings; the result records the whole config it was trained with."""
    spec = {"name": "edited", "results": str(tmp_path / "results"), "runs_dir": str(tmp_path / "runs"),
            "common": {"total_steps": 16 * 32 * 2, "seeds": 1, "num_envs": 16, "num_minibatches": 4,
                       "episode_length": 50, "iterations_per_chunk": 2, "eval_episodes": 0, "progress": False},
            "tasks": ["toy_balance"], "variants": [{"algo": "ppo2"}]}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert sweep.main([str(path)]) == 0
    result_file = tmp_path / "results" / "edited" / "toy_balance_ppo2.json"
    recorded = json.loads(result_file.read_text())["config"]
    assert recorded["learning_rate"] == 3e-4 and recorded["num_envs"] == 16
    spec["common"]["learning_rate"] = 0.001
    spec["variants"].append({"algo": "ppn", "depth": 1})
    path.write_text(yaml.safe_dump(spec))
    before = result_file.read_text()
    capsys.readouterr()
    assert sweep.main([str(path)]) == 2
    err = capsys.readouterr().err
    assert ("toy_balance_ppo2 finished with learning_rate=0.0003, but the spec now gives it learning_rate=0.001"
            in err)
    assert result_file.read_text() == before
    assert not (tmp_path / "runs" / "edited" / "toy_balance_ppn_d1").exists()  # nothing trained


@pytest.mark.full  # two programs trained: the default tier keeps its five minutes
def test_the_next_program_compiles_ahead_while_one_trains(tmp_path, monkeypatch):
    """On an accelerator a sweep hands its next program's fresh runs to `runner.compile_ahead` (on a thread) before
    the first program trains, once for each program after the first, and its results are unchanged by it."""
    from ppn_jax import runner

    asked = []
    monkeypatch.setattr(sweep, "compiles_ahead", lambda deadline: deadline is None)
    monkeypatch.setattr(runner, "compile_ahead", lambda configs: asked.append([c.run_name for c in configs]))
    spec = {"name": "ahead", "results": str(tmp_path / "results"), "runs_dir": str(tmp_path / "runs"),
            "share_programs": False,
            "common": {"total_steps": 16 * 32 * 2, "seeds": 1, "num_envs": 16, "num_minibatches": 4,
                       "episode_length": 50, "iterations_per_chunk": 2, "eval_episodes": 0, "progress": False},
            "tasks": ["toy_balance"], "variants": [{"algo": "ppo2"}, {"algo": "ppn", "depth": 1}]}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert sweep.main([str(path)]) == 0
    assert asked == [["toy_balance_ppn_d1"]]
    assert sorted(os.listdir(tmp_path / "results" / "ahead")) == ["toy_balance_ppn_d1.json", "toy_balance_ppo2.json"]


def test_two_runs_that_one_label_cannot_tell_apart_stop_the_analysis(tmp_path, capsys):
    results = tmp_path / "results"
    synthetic(results, "lr", "ant", "ppo2", None, [800.0, 1200.0])
    result = json.loads((results / "lr" / "ant_ppo2.json").read_text())
    (results / "lr" / "ant_ppo2_lr3.json").write_text(json.dumps(result))
    assert analysis.main([str(results), "--out", str(tmp_path / "out")]) == 2
    assert "would share the row 'PPO2' on ant, but they are two runs" in capsys.readouterr().err


SPEC_ERRORS = [
    ("name: x\nvariant: []\n", "unknown sweep spec key 'variant'"),
    ("runs: [{task: ant}]\nablation: {modes: [mpc, dream]}\n", "has an ablation it cannot run"),
    ("runs: [{task: ant, algo: ppn, depth: 0}]\n", "depth=0 is not accepted"),
    # a repeated key would silently drop runs or reset fields: refused with its line
    ("tasks: [ant]\nvariants: [{algo: ppo2}]\ncommon: {seeds: 2}\nvariants: [{algo: ppn}]\n",
     r"at line 4 \(key 'variants' appears twice\)"),
    ("runs: [{task: ant, seeds: 2, seeds: 3}]\n", "key 'seeds' appears twice"),
    ("tasks: [ant]\nvariants: [{}]\npreset: paper\n", "preset 'paper' is not one of baselines"),
]


@pytest.mark.parametrize(("text", "message"), SPEC_ERRORS)
def test_sweep_spec_errors(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(specs.ConfigError, match=message):
        specs.load_spec(str(path))


def synthetic(folder, experiment, task, algo, depth, finals, evals=None, seed=0):
    rng = np.random.default_rng(len(finals))
    curves = {str(k): {"env_steps": [1000, 2000, 3000], "episode_return": list(rng.normal(v / 2, 1, 3))}
              for k, v in enumerate(finals, seed)}
    result = {"task": task, "algo": algo, "depth": depth, "clipping": None if algo == "ppo2" else "grounded",
              "network": "ppn", "seeds": len(finals), "steps": 3000,
              "final_return_by_seed": {str(k): v for k, v in enumerate(finals, seed)},
              "eval_return_by_seed": None if evals is None else {str(k): v for k, v in enumerate(evals, seed)},
              "curves": curves}
    os.makedirs(folder / experiment, exist_ok=True)
    name = f"{tasks.slug(task)}_{algo}" + (f"_d{depth}" if depth else "") + (f"_seed{seed}" if seed else "")
    (folder / experiment / f"{name}.json").write_text(json.dumps(result))


def test_analysis_means_stds_cdf_and_plots(tmp_path):
    results = tmp_path / "results"
    ant_ppn = [1500.0, 1700.0, 900.0, 2100.0]
    synthetic(results, "baseline", "ant", "ppn", 2, ant_ppn, evals=[1.0, 2.0, 3.0, 4.0])
    synthetic(results, "baseline", "ant", "ppo2", None, [800.0, 1200.0, 1000.0])
    synthetic(results, "baseline", "walker2d", "ppo2", None, [3000.0, 2500.0])
    synthetic(results, "depth", "walker2d", "ppn", 5, [100.0, 300.0])
    written = report.analyse(str(results), str(tmp_path / "docs"))

    with open(written["summary"]) as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[:8] == ["task", "algo", "depth", "clipping", "seeds", "steps", "mean_return", "std_return"]
    ant = next(r for r in rows if r["task"] == "ant" and r["algo"] == "ppn")
    assert float(ant["mean_return"]) == pytest.approx(np.mean(ant_ppn))
    assert float(ant["std_return"]) == pytest.approx(np.std(ant_ppn))
    assert float(ant["eval_mean_return"]) == pytest.approx(2.5)

    got = analysis.normal_cdf(ant_ppn, analysis.CDF_POINTS["ant"])
    mean, std = stats.norm.fit(ant_ppn)  # maximum likelihood, the same fit
    np.testing.assert_allclose(got, stats.norm.cdf([2, 20, 200, 2000], mean, std), rtol=1e-9)
    tables = _pages(written["report"])
    assert "# Results: baseline" in tables and "# Results: depth" in tables and "## Beside the paper" in tables
    assert f"| PPN d=2 | {got[0]:.3f} | {got[1]:.3f} | {got[2]:.3f} | {got[3]:.3f} |" in tables
    assert f"{np.mean(ant_ppn):.1f} +- {np.std(ant_ppn):.1f}" in tables
    # Every p-value is Welch's test of the seeds' final returns, here beside the paper's number and per experiment.
    p = stats.ttest_ind(ant_ppn, [800.0, 1200.0, 1000.0], equal_var=False).pvalue
    ant_cell = f"{np.mean(ant_ppn):.1f} +- {np.std(ant_ppn):.1f}"
    assert f"| ant | 1602 | 1000.0 +- 163.3 |  | **{ant_cell}** |  | {p:.3f} |" in tables
    assert f"| ant | PPN d=2 | {ant_cell} [4] | {p:.3f} |" in tables

    for experiment in ("baseline", "depth"):
        with open(written[experiment], "rb") as f:
            png = f.read()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


def _pages(summary_page: str) -> str:
    """The results page and, after it, each experiment's page."""
    folder = os.path.join(os.path.dirname(summary_page), report.EXPERIMENT_PAGES)
    texts = []
    for path in [summary_page, *(os.path.join(folder, n) for n in sorted(os.listdir(folder)))]:
        with open(path) as f:
            texts.append(f.read())
    return "\n".join(texts)


def test_the_gym_baseline_stands_beside_the_paper_and_openai_baselines(tmp_path):
    results = tmp_path / "results"
    hopper_d2 = [2000.0, 2400.0, 1800.0]  # 2066.7 +- 249.4: the paper's 2172 lies within
    synthetic(results, "gym_baseline", "gym/Hopper-v4:newton4", "ppn", 2, hopper_d2)
    synthetic(results, "gym_baseline", "gym/Hopper-v4:newton4", "ppn", 1, [900.0, 1100.0])
    synthetic(results, "gym_baseline", "gym/Hopper-v4:newton4", "ppo2", None, [1500.0, 1700.0, 1600.0])
    synthetic(results, "gym_baseline", "gym/Ant-v4", "ppn", 2, [500.0, 700.0])
    written = report.analyse(str(results), str(tmp_path / "docs"))
    page = _pages(written["report"])
    assert "## Beside the paper, on Gymnasium's tasks" in page
    p = stats.ttest_ind(hopper_d2, [1500.0, 1700.0, 1600.0], equal_var=False).pvalue
    hopper = next(line for line in page.splitlines() if line.startswith("| hopper | `gym/Hopper-v4:newton4` |"))
    assert "| 2172 | 2316 | 1600.0 +- 81.6 | 1000.0 +- 100.0 | **2066.7 +- 249.4** |" in hopper
    assert hopper.endswith(f"| {p:.3f} | yes: d=2 |")
    ant = next(line for line in page.splitlines() if line.startswith("| ant | `gym/Ant-v4` |"))
    assert "| 1602 |  |" in ant and ant.endswith("| no: ours lower |")
    assert "gym/Ant-v4: a normal fitted to the seeds' final returns" in page  # the paper's CDF, on its successor


def test_more_seeds_of_a_run_merge_into_its_row(tmp_path, capsys):
    """A run trained again from seed 5 (`<run>_seed5`) is one row of 10 seeds: statistics, tests and curves."""
    results = tmp_path / "results"
    first, more = [1000.0, 1200.0, 900.0, 1100.0, 1300.0], [800.0, 1500.0, 1000.0, 1250.0, 950.0]
    synthetic(results, "gap", "hopper", "ppo2", None, first, evals=[1.0] * 5)
    synthetic(results, "gap", "hopper", "ppo2", None, more, seed=5)
    synthetic(results, "gap", "hopper", "ppn", 2, [700.0, 900.0, 800.0])
    config = dataclasses.replace(specs.load_spec(write_spec(tmp_path))[1][0], seed=5)
    assert specs.run_name(config) == "toy_balance_ppo2_seed5"

    merged = analysis.load_results(str(results))
    ppo2 = next(r for r in merged if r["algo"] == "ppo2")
    assert len(merged) == 2 and ppo2["seeds"] == 10 and ppo2["run"] == "hopper_ppo2"
    assert sorted(ppo2["final_return_by_seed"], key=int) == [str(k) for k in range(10)]
    assert sorted(ppo2["curves"], key=int) == [str(k) for k in range(10)]
    assert ppo2["eval_return_by_seed"] is None  # the second part made no evaluation
    table = "\n".join(analysis.comparison_table(merged))
    p = stats.ttest_ind([700.0, 900.0, 800.0], first + more, equal_var=False).pvalue
    assert f"| hopper | PPN d=2 | 800.0 +- 81.6 [3] | {p:.3f} |" in table
    assert f"| hopper | PPO2 | {np.mean(first + more):.1f} +- {np.std(first + more):.1f} [10] |" in table

    synthetic(results, "gap", "hopper", "ppn", 2, [1.0, 2.0], seed=2)  # seed 2 is already there
    with pytest.raises(analysis.SeedPartError, match="hopper_ppn_d2_seed2 is not more seeds of hopper_ppn_d2"):
        analysis.load_results(str(results))
    os.remove(results / "gap" / "hopper_ppn_d2.json")
    assert report.main([str(results), "--out", str(tmp_path / "docs")]) == 2  # one sentence, no report
    assert "adds seeds to hopper_ppn_d2, which has no result" in capsys.readouterr().err


def test_analysis_of_a_corrupt_result_file_names_it_in_one_sentence(tmp_path, capsys):
    results = tmp_path / "results"
    synthetic(results, "baseline", "ant", "ppo2", None, [800.0, 1200.0])
    (results / "baseline" / "ant_ppn_d2.json").write_text('{"task": "ant", "final_ret')
    assert analysis.main([str(results), "--out", str(tmp_path / "docs")]) == 2
    err = capsys.readouterr().err
    assert f"result file {results / 'baseline' / 'ant_ppn_d2.json'} is not valid JSON" in err
    assert "Traceback" not in err and not (tmp_path / "docs" / "results.md").exists()


def test_shipped_sweep_specs_load():
    folder = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "configs", "sweeps")
    counts = {name: len(specs.load_spec(os.path.join(folder, name))[1]) for name in sorted(os.listdir(folder))}
    assert counts == {"baseline.yaml": 24, "baseline_network.yaml": 8, "clipping.yaml": 16, "depth.yaml": 8,
                      "heads.yaml": 4, "ppn_check.yaml": 4, "smoke.yaml": 3, "hopper_gap.yaml": 28,
                      "baseline_real_state_full.yaml": 14, "more_tasks.yaml": 10, "gym_baseline.yaml": 24,
                      "gym_real_state_full.yaml": 14, "reset_states.yaml": 8, "calibration.yaml": 40}


def test_variants_sort_with_their_depths_as_numbers():
    labels = ["PPO2", "PPN d=10", "PPN d=2 ungrounded", "PPN d=2", "PPN d=5"]
    expected = ["PPN d=2", "PPN d=2 ungrounded", "PPN d=5", "PPN d=10", "PPO2"]
    assert sorted(labels, key=analysis.variant_order) == expected


def test_final_returns_take_the_last_iterations_or_the_last_that_reported():
    def row(iteration, seed, value):
        return {"iteration": iteration, "seed": seed, "episode_return": value}

    # Seed 0 reports every iteration; seed 1 only every 31st, as halfcheetah's 1000-step episodes do.
    rows = [row(i, 0, float(i)) for i in range(1, 41)]
    rows += [row(i, 1, float(i) if i % 31 == 0 else None) for i in range(1, 41)]
    assert runlog.final_returns(rows) == {0: float(np.mean(range(31, 41))), 1: 31.0}
    assert runlog.final_returns(rows, last=3) == {0: 39.0, 1: 31.0}
    # Rows without episodes only move the window by their iteration numbers.
    reported = [r for r in rows if r["episode_return"] is not None or r["iteration"] == 40]
    assert runlog.final_returns(reported) == runlog.final_returns(rows)


def test_the_committed_report_is_what_the_report_command_writes(tmp_path):
    """docs/results.md and its experiment pages hold no number typed by hand: written again from the committed
    results, they are unchanged; the summary page stays short."""
    root = ROOT
    results = analysis.load_results(os.path.join(root, "results"))
    path = report.write_report(results, os.path.join(root, "results"), str(tmp_path / "results.md"))
    with open(path) as new, open(os.path.join(root, "docs", "results.md")) as committed:
        page = new.read()
        assert page == committed.read()
    assert len(page.splitlines()) <= 250
    written = sorted(os.listdir(tmp_path / report.EXPERIMENT_PAGES))
    assert written == sorted(os.listdir(os.path.join(root, "docs", report.EXPERIMENT_PAGES)))
    for name in written:
        assert f"]({report.EXPERIMENT_PAGES}/{name})" in page
        with open(tmp_path / report.EXPERIMENT_PAGES / name) as new, \
                open(os.path.join(root, "docs", report.EXPERIMENT_PAGES, name)) as committed:
            assert new.read() == committed.read(), name


def test_the_committed_summary_names_each_row_once(tmp_path):
    """results/summary.csv is what the report command writes, and experiment, task and variant name one row."""
    root = ROOT
    path = str(tmp_path / "summary.csv")
    analysis.write_summary_csv(analysis.summary_rows(analysis.load_results(os.path.join(root, "results"))), path)
    with open(path) as new, open(os.path.join(root, "results", "summary.csv")) as committed:
        assert new.read() == committed.read()
    with open(path) as f:
        keys = [(r["experiment"], r["task"], r["variant"]) for r in csv.DictReader(f)]
    assert len(keys) == len(set(keys))


def test_named_pairs_of_variants_are_tested_against_each_other():
    def run(algo, depth, finals, options=None):
        return {"task": "hopper", "algo": algo, "depth": depth, "clipping": None if algo == "ppo2" else "grounded",
                "network": "ppn", "seeds": len(finals), "options": options,
                "final_return_by_seed": {str(k): v for k, v in enumerate(finals)}}

    squared = {"regression_loss": "squared"}
    squared_ppo2, squared_ppn = [900.0, 1300.0, 700.0], [2000.0, 1500.0, 2400.0]
    results = [run("ppo2", None, [1000.0, 1200.0]), run("ppo2", None, squared_ppo2, squared),
               run("ppn", 2, squared_ppn, squared)]
    pair = ["PPO2 (squared loss)", "PPN d=2 (squared loss)"]
    table = "\n".join(analysis.pair_table(results, [pair]))
    p = stats.ttest_ind(squared_ppo2, squared_ppn, equal_var=False).pvalue
    assert (f"| hopper | PPO2 (squared loss) | 966.7 +- 249.4 [3] | PPN d=2 (squared loss) | 1966.7 +- 368.2 [3] | "
            f"{p:.3f} |") in table
    with pytest.raises(ValueError, match="PPN d=3"):  # a misspelt label is an error, not a missing row
        analysis.pair_table(results, [["PPO2", "PPN d=3"]])


def test_plots_leave_the_callers_matplotlib_backend_and_figures_alone(tmp_path):
    # A notebook's inline plots stop showing if the library switches the backend (a run writes its curve first).
    script = f"""
import matplotlib
matplotlib.use("svg")
import matplotlib.pyplot as plt
from ppn_jax import analysis, plots
plt.figure()
rows = [{{"seed": s, "env_steps": t, "episode_return": float(t + s)}} for s in (0, 1) for t in (100, 200)]
summary = {{"env_steps": 200, "seeds": 2, "task": "toy_balance", "algo": "ppn", "eval_mean_return": 1.0,
            "eval_std_return": 0.5}}
plots.plot_run(rows, summary, {str(tmp_path / "curve.png")!r})
result = {{"task": "toy_balance", "algo": "ppn", "depth": 2, "clipping": "grounded", "network": "ppn", "seeds": 2,
          "steps": 200, "curves": plots.runlog.learning_curves(rows)}}
plots.plot_experiment([result], {str(tmp_path / "experiment.png")!r}, analysis.variant, analysis.variant_order)
metric_rows = [{{"iteration": i, "seed": s, "loss": 1.0 / i, "policy_loss": [0.1 * i, 0.0],
                 "reward_loss": [0.0, 0.0]}} for s in (0, 1)
               for i in (1, 2)]
plots.plot_metrics(metric_rows, "toy", {str(tmp_path / "metrics.png")!r})
print(matplotlib.get_backend(), plt.get_fignums())
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert done.stdout.split("\n")[-2] == "svg [1]"
    assert "No artists" not in done.stderr  # a metric zero at every depth draws no line and asks for no legend
    assert (tmp_path / "curve.png").stat().st_size > 0 and (tmp_path / "experiment.png").stat().st_size > 0
    assert (tmp_path / "metrics.png").read_bytes()[:4] == b"\x89PNG"


def test_the_analysis_command_writes_tables_and_figures_of_a_users_results(tmp_path):
    results = tmp_path / "results"
    ppn, ppo2 = [1500.0, 1700.0, 900.0, 2100.0], [800.0, 1200.0, 1000.0]
    synthetic(results, "mine", "ant", "ppn", 2, ppn)
    synthetic(results, "mine", "ant", "ppo2", None, ppo2)
    assert analysis.main([str(results), "--out", str(tmp_path / "out")]) == 0
    page = (tmp_path / "out" / "results.md").read_text()
    p = stats.ttest_ind(ppn, ppo2, equal_var=False).pvalue
    assert "## mine" in page and f"| ant | PPN d=2 | {np.mean(ppn):.1f} +- {np.std(ppn):.1f} [4] | {p:.3f} |" in page
    assert "Beside the paper" not in page and "ant: a normal fitted" in page  # the user's page, not ours
    assert (tmp_path / "out" / "figures" / "mine.png").read_bytes()[:4] == b"\x89PNG"
    assert (results / "summary.csv").exists()


def _calibration_run(task, algo, finals, experiment="calibration", depth=None, network="baselines", **options):
    return {"task": task, "algo": algo, "depth": depth, "clipping": None if algo == "ppo2" else "grounded",
            "network": network, "preset": None if experiment == "gym_baseline" else "baselines", "num_envs": 64,
            "unroll_length": 32, "seeds": len(finals), "options": options, "experiment": experiment,
            "final_return_by_seed": {str(k): v for k, v in enumerate(finals)}}


def test_the_claim_is_tested_against_the_strongest_ppo2():
    """A ladder rung becomes the strongest PPO2 only where it beats baselines' configuration at p < 0.05; each PPN
    run is ahead, level or behind it by Welch's test."""
    task = "gym/Hopper-v4:newton4"
    base = [2000.0, 2100.0, 1900.0, 2050.0, 1950.0]
    noisy_rung = [2600.0, 1200.0, 3000.0, 1500.0, 2700.0]  # higher mean, within noise
    results = [_calibration_run(task, "ppo2", base), _calibration_run(task, "ppo2", noisy_rung, std_mode="schedule"),
               _calibration_run(task, "ppo2", [1000.0, 1100.0, 900.0], experiment="gym_baseline", network="ppn"),
               _calibration_run(task, "ppn", [1000.0, 1200.0, 1100.0], experiment="gym_baseline", depth=2,
                                network="ppn")]
    assert report.strongest_ppo2(results, task) is results[0]
    table = "\n".join(report.claim_table(results))
    p = stats.ttest_ind([1000.0, 1200.0, 1100.0], base, equal_var=False).pvalue
    assert f"| hopper | d=2, the paper's settings | 3 | 1100.0 +- 81.6 | baselines' configuration (64 x 32) | 5 | " \
           f"2000.0 +- 70.7 | {p:.3f} | behind |" in table
    better = _calibration_run(task, "ppo2", [3000.0, 3100.0, 2900.0], regression_loss="huber")
    assert report.strongest_ppo2([*results, better], task) is better


def test_the_page_writer_checks_the_verdicts_that_the_prose_states():
    """report.yaml states a verdict for every row of the claim's table; one that the results contradict, one
    missing and one for a row the table lacks each stop the page with a sentence naming the row."""
    task = "gym/Hopper-v4:newton4"
    results = [_calibration_run(task, "ppo2", [2000.0, 2100.0, 1900.0, 2050.0, 1950.0]),
               _calibration_run(task, "ppn", [1000.0, 1200.0, 1100.0], experiment="gym_baseline", depth=2,
                                network="ppn")]
    pairs = report._claim_pairs(results)
    report.check_verdicts({"hopper": {"d=2": "behind"}}, pairs, "claim_verdicts")
    with pytest.raises(analysis.ResultError, match="says hopper d=2 is level, but the results put it behind"):
        report.check_verdicts({"hopper": {"d=2": "level"}}, pairs, "claim_verdicts")
    with pytest.raises(analysis.ResultError, match="states no verdict for hopper d=2"):
        report.check_verdicts({}, pairs, "claim_verdicts")
    with pytest.raises(analysis.ResultError, match="hopper d=1, which has no row"):
        report.check_verdicts({"hopper": {"d=2": "behind", "d=1": "level"}}, pairs, "claim_verdicts")


def test_ppn_is_set_against_ppo2_on_its_own_network_and_settings():
    """Each calibration PPN run meets the PPO2 run of its task, network, layout and options, not baselines'
    configuration on baselines' network."""
    task = "gym/Walker2d-v4:newton4"
    same, ppn = [2000.0, 2200.0, 1800.0], [1500.0, 1700.0, 1600.0]
    results = [_calibration_run(task, "ppo2", [3000.0, 3100.0, 2900.0]),
               _calibration_run(task, "ppo2", same, network="ppn"),
               _calibration_run(task, "ppn", ppn, depth=2, network="ppn"),
               _calibration_run(task, "ppn", ppn, experiment="gym_baseline", depth=2, network="ppn")]
    table = report.same_network_table(results)
    p = stats.ttest_ind(ppn, same, equal_var=False).pvalue
    assert table[2:] == [f"| walker2d | d=2 | 3 | 1600.0 +- 81.6 | baselines' configuration (64 x 32) with ppn network "
                         f"| 3 | 2000.0 +- 163.3 | {p:.3f} | {'behind' if p < 0.05 else 'level'} |", ""]


@pytest.mark.full  # a shipped spec's runs, trained whole
def test_a_shipped_spec_trains_into_folders_of_ones_own(tmp_path, capsys):
    """--results and --runs_dir send a spec's results and run directories elsewhere, so a spec whose results are
    committed trains again instead of skipping every run."""
    spec = os.path.join(ROOT, "configs", "sweeps", "smoke.yaml")
    name = specs.load_spec(spec)[1][0].run_name
    args = [spec, "--only", name, "--results", str(tmp_path / "mine"), "--runs_dir", str(tmp_path / "runs")]
    assert sweep.main(args) == 0
    assert (tmp_path / "mine" / "smoke" / f"{name}.json").exists()
    assert (tmp_path / "runs" / "smoke" / name / "summary.json").exists()
    assert sweep.main(args) == 0 and "skipped" in capsys.readouterr().out


def test_only_runs_the_named_runs_in_the_order_given(tmp_path, capsys):
    """Runs go in the order --only names them (the status lines follow it), so a deadline cuts the last named."""
    spec = os.path.join(ROOT, "configs", "sweeps", "smoke.yaml")
    first, *_, last = [c.run_name for c in specs.load_spec(spec)[1]]
    folders = ["--results", str(tmp_path / "results"), "--runs_dir", str(tmp_path / "runs")]
    assert sweep.main([spec, "--only", last, first, last, "--minutes", "0", *folders]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == [last, first]
    assert all(line.endswith("not started") for line in lines)  # the deadline had passed before the first


def test_the_ladder_puts_the_tasks_own_solver_beside_its_variant():
    newton4 = _calibration_run("gym/Swimmer-v4:newton4", "ppo2", [30.0, 35.0, 25.0])
    own_solver = _calibration_run("gym/Swimmer-v4", "ppo2", [40.0, 45.0, 35.0])
    table = "\n".join(report.ladder_table([newton4, own_solver]))
    p = stats.ttest_ind([40.0, 45.0, 35.0], [30.0, 35.0, 25.0], equal_var=False).pvalue
    assert f"| gym/Swimmer-v4:newton4 | the task's own solver settings (`gym/Swimmer-v4`) | 3 | 40.0 +- 4.1 | " \
           f"{p:.3f} |" in table
    assert "| gym/Swimmer-v4 | baselines' configuration |" not in table  # no group of its own
