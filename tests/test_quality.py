"""Lint, types and the README's examples, so that `pytest` alone checks all of it."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import DemoRun

import gazelog.formats

ROOT = Path(__file__).resolve().parents[1]


def _tool(name: str) -> str:
    path = Path(sys.executable).with_name(name)
    found = str(path) if path.exists() else shutil.which(name)
    if found is None:
        pytest.skip(f"{name} is not installed (pip install -e '.[test]')")
    return found


def test_ruff_is_clean() -> None:
    proc = subprocess.run([_tool("ruff"), "check", "--output-format", "concise", "."], cwd=ROOT,
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_mypy_strict_is_clean(tmp_path: Path) -> None:
    if Path(gazelog.formats.__file__).parent == ROOT / "formats":
        # A default (lenient) editable install maps gazelog.formats with an import hook mypy cannot follow.
        pytest.skip("mypy needs the strict editable install: pip install -e . --config-settings editable_mode=strict")
    # Run from outside the checkout so mypy checks the installed package, not the bare gazelog/ folder.
    proc = subprocess.run([_tool("mypy"), "--config-file", str(ROOT / "pyproject.toml"), "-p", "gazelog"],
                          cwd=tmp_path, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_readme_python_examples_run(demo_run: DemoRun, monkeypatch: pytest.MonkeyPatch) -> None:
    # The examples read what `gazelog demo` wrote (./gazelog-demo) and write ./my-dataset next to it.
    assert demo_run.code == 0
    monkeypatch.chdir(demo_run.out.parent)
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(encoding="utf-8"), re.S)
    assert len(blocks) >= 2
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {"__name__": "readme"})
    assert (demo_run.out.parent / "my-dataset" / "gazelog.json").is_file()


def test_ci_runs_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split("## Two commands", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    commands = [line for line in block.splitlines() if line.strip() and not line.startswith("#")]
    # The second of the two commands is CI's script itself; the README spells out what it runs.
    assert commands[1] == ".ci/run"
    script = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    tests = next(line for line in script if line.endswith("&& pytest"))
    assert f"`{tests}`" in readme.replace("\n", " ")
    assert any("apt-get install" in line and "chromium" in line for line in script)
    assert os.access(ROOT / ".ci" / "run", os.X_OK)
