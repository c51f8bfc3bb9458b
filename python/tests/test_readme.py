"""Every Python snippet of python/README.md that needs no cluster address runs as a program."""

import re
import subprocess
import sys

import pytest

from conftest import REPO

README = REPO / "python" / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_readme_has_snippets():
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize("k", range(len(BLOCKS)))
def test_readme_snippet(k, tmp_path):
    code = BLOCKS[k]
    if "# not run by the tests" in code:
        pytest.skip("needs a cluster address")
    script = tmp_path / f"snippet_{k}.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"snippet {k} failed:\n{code}\n--- stdout\n{r.stdout}\n--- stderr\n{r.stderr}"
    assert r.stdout.strip(), "the snippet printed nothing"
