"""The README's Python lines run as written (on the toy task and a few iterations, to stay quick)."""

import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_the_readmes_python_lines_run(capsys):
    with open(os.path.join(ROOT, "README.md")) as f:
        (code,) = re.findall(r"## Ten lines of Python\n\n```python\n(.*?)```", f.read(), re.S)
    assert len(code.strip().splitlines()) <= 10
    quick = code.replace('task="inverted_pendulum"', 'task="toy_balance"').replace("total_steps=100_000",
                                                                                 "total_steps=4096")
    assert quick != code
    exec(compile(quick, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("compiling") and printed[-1].startswith("[")
