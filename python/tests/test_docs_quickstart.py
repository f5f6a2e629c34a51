"""The README's Python quick start runs as written, with only what
`pip install ./python` installs (issue 13: the quick start works after the
documented install)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = ["README.md"]


def python_blocks(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_the_pages_have_python_snippets():
    for page in PAGES:
        assert python_blocks(page), f"{page} shows no Python"


@pytest.mark.parametrize("page", PAGES)
def test_snippets_run_without_extras(page, tmp_path):
    for i, block in enumerate(python_blocks(page)):
        # A fresh interpreter that cannot import pandas: the snippet must not need it.
        guard = "import sys\nsys.modules['pandas'] = None\n"
        script = tmp_path / f"snippet_{i}.py"
        script.write_text(guard + block, encoding="utf-8")
        run = subprocess.run(
            [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True
        )
        assert run.returncode == 0, f"{page} snippet {i}:\n{block}\n{run.stderr}"
