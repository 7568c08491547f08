"""The lint and the type check, so that the README's ``python -m pytest -q`` runs them as CI does.

``ruff check .`` (the rules in pyproject.toml: line length, complexity, numpydoc docstrings on the public API,
a return type on every public function) and ``mypy`` (on ``lmpgran/``, ``check_untyped_defs``) must pass with
no finding.  ``.ci/run`` runs both before the tests as well, so that CI stops at once on a finding.
"""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(module, *args):
    """``python -m module args`` in the project's root: (exit status, what it printed)."""
    done = subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, check=False)
    if "No module named" in done.stderr and module in done.stderr:
        pytest.fail(f"{module} is not installed: pip install -e '.[test]'")
    return done.returncode, done.stdout + done.stderr


def test_ruff_finds_nothing():
    status, said = _run("ruff", "check", "--no-cache", ".")
    assert status == 0, said


def test_mypy_finds_nothing():
    status, said = _run("mypy")
    assert status == 0, said
    assert "Success: no issues found" in said


def test_the_rules_stay_selected():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    lint = config["tool"]["ruff"]["lint"]
    assert config["tool"]["ruff"]["line-length"] == 120
    assert {"E501", "C901", "D", "ANN201"} <= set(lint["extend-select"])
    assert lint["pydocstyle"]["convention"] == "numpy"
    mypy = config["tool"]["mypy"]
    assert mypy["files"] == ["lmpgran"]
    assert mypy["check_untyped_defs"] is True


def test_a_public_function_without_a_return_type_is_found(tmp_path):
    """The rule set catches what it is there for (the project's config, on a module of its own)."""
    module = tmp_path / "example.py"
    module.write_text('"""A module."""\n\n\ndef public(x: int):\n    """Double."""\n    return 2 * x\n\n\n'
                      'def _private(x):\n    return x\n\n\n'
                      'def undocumented() -> None:\n    pass\n\n\n'
                      'def long_line() -> str:\n    """Long."""\n    return "' + "x" * 120 + '"\n')
    status, said = _run("ruff", "check", "--no-cache", "--output-format", "concise", "--config",
                        str(ROOT / "pyproject.toml"), str(module))
    assert status == 1
    found = {line.split()[1] for line in said.splitlines() if line.startswith(str(module))}
    assert found == {"ANN201", "D103", "E501"}, said
