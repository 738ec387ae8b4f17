"""Both notebooks run top to bottom in smoke size (SMOKE=1), failing on any error."""

import os

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "notebooks")


@pytest.mark.parametrize("name", ["quickstart.ipynb", "seed_sweep.ipynb"])
def test_notebook_runs_in_smoke_size(name, monkeypatch):
    monkeypatch.setenv("SMOKE", "1")
    if name == "seed_sweep.ipynb":  # one program that trains 12 agents: XLA's defaults run it faster than they compile
        monkeypatch.setenv("XLA_FLAGS", os.environ["XLA_FLAGS"].replace(os.environ["PPN_JAX_TEST_XLA_FLAGS"], ""))
    notebook = nbformat.read(os.path.join(NOTEBOOKS, name), as_version=4)
    NotebookClient(notebook, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": NOTEBOOKS}}).execute()
    outputs = "".join(o.get("text", "") for cell in notebook.cells for o in cell.get("outputs", []))
    assert "devices:" in outputs


def test_notebooks_are_built_from_build_py():
    import importlib.util

    spec = importlib.util.spec_from_file_location("build", os.path.join(NOTEBOOKS, "build.py"))
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    for name in build.NOTEBOOKS:
        committed = nbformat.read(os.path.join(NOTEBOOKS, name), as_version=4)
        built = build.build(name)
        assert {k: committed.metadata.get(k) for k in built.metadata} == built.metadata
        assert [(c.cell_type, c.source) for c in committed.cells] == [(c.cell_type, c.source) for c in built.cells], \
            "run python notebooks/build.py --execute and commit the notebooks"
        assert any(cell.get("outputs") for cell in committed.cells), "commit the notebooks with their outputs"


@pytest.mark.parametrize(("repo", "target"), [
    (None, ["-e", "{root}[analysis,render]"]),                 # the checkout around the notebooks
    ("{root}", ["-e", "{root}[analysis,render]"]),             # a plain folder
    ("file://{root}", ["-e", "{root}[analysis,render]"]),      # a file:// URL, which older pips reject
    ("https://example.org/ppn_jax.git", ["ppn_jax[analysis,render] @ git+https://example.org/ppn_jax.git"]),
    ("git@example.org:me/ppn_jax.git", ["ppn_jax[analysis,render] @ git+ssh://git@example.org/me/ppn_jax.git"]),
])
def test_the_install_cell_takes_a_folder_or_a_git_url(repo, target, monkeypatch):
    import importlib.util
    import shutil
    import subprocess

    root = os.path.dirname(NOTEBOOKS)
    spec = importlib.util.spec_from_file_location("build", os.path.join(NOTEBOOKS, "build.py"))
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    if repo is None:
        monkeypatch.delenv("PPN_JAX_REPO", raising=False)
    else:
        monkeypatch.setenv("PPN_JAX_REPO", repo.format(root=root))
    monkeypatch.chdir(NOTEBOOKS)
    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None if name == "ppn_jax" else real_find_spec(name))
    monkeypatch.setattr(shutil, "which", lambda name: None)  # no GPU: no CUDA extra
    calls = []
    monkeypatch.setattr(subprocess, "run", lambda args, check: calls.append(args))
    exec(build.INSTALL, {})
    assert calls[0][-len(target):] == [t.format(root=root) for t in target]
