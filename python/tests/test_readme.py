"""The Python examples of the README and of python/README.md run as written."""

from __future__ import annotations

import re

import pytest

from conftest import ROOT

def _blocks(path):
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


MAIN = _blocks(ROOT / "README.md")
PACKAGE = _blocks(ROOT / "python" / "README.md")
BLOCKS = MAIN + PACKAGE


def test_the_readmes_have_their_examples():
    assert len(MAIN) >= 1, "the README shows a few lines of Python"
    assert len(PACKAGE) >= 3, "python/README.md shows the package's examples"


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_example_runs(index, capsys):
    code = BLOCKS[index]
    if "import torch" in code:
        pytest.importorskip("torch")
    if "stable_baselines3" in code:
        pytest.importorskip("stable_baselines3")
    exec(compile(code, f"python block {index} of the READMEs", "exec"), {})
    assert capsys.readouterr().out.strip(), "every example prints its result"
