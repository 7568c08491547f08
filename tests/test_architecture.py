"""The house rules of docs/architecture.md, checked: who may import whom, where engine names and
file names are spelled, how long a module may be, and that the analysis side runs without LAMMPS."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "lmpgran"
#: Package → the packages it may import (lower layers only).  ``model`` may import the engines'
#: registry (``lmpgran.engines`` itself: engine names and engine-specific checks), nothing below it.
ALLOWED = {
    "errors": set(),
    "model": {"errors", "engines"},
    "io": {"errors", "model"},
    "engines": {"errors", "model", "io"},
    "analysis": {"errors", "model", "io", "engines"},
    "driver": {"errors", "model", "io", "engines", "analysis"},
    "plot": {"errors", "model", "analysis"},
    "report": {"errors", "model", "io", "engines", "analysis", "plot"},
    "paper": {"errors", "model", "io", "engines", "analysis", "plot", "report", "driver"},
    "cli": {"errors", "model", "io", "engines", "analysis", "driver", "plot", "report", "paper"},
}
#: ``lmpgran.progress`` (the progress setting and its bars) sits beside ``errors``: any package may show progress.
ALLOWED["progress"] = set()
for _allowed in ALLOWED.values():
    _allowed.add("progress")
MAX_LINES = 500


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        yield path, parts[0]


def _imports(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("lmpgran"):
            if node.module == "lmpgran":
                yield from (f"lmpgran.{a.name}" for a in node.names)
            else:
                yield node.module
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("lmpgran"))


@pytest.mark.parametrize(("path", "package"), list(_modules()), ids=lambda v: str(v).split("lmpgran/")[-1])
def test_imports_go_down_the_layers(path, package):
    if package in ("__init__", "__main__"):
        return  # the public API and the entry point may import anything, lazily
    allowed = ALLOWED[package.removesuffix(".py")] | {package}
    for name in _imports(path):
        parts = name.split(".")
        target = parts[1] if len(parts) > 1 else "lmpgran"
        if target == "__version__":
            continue
        assert target in allowed, f"{path.name} ({package}) imports {name}"
        if package == "model" and target == "engines":
            assert name == "lmpgran.engines", f"{path.name}: the model may use the engines' registry only, not {name}"


def test_engine_names_only_in_their_engines():
    spelled = [path.relative_to(PACKAGE).as_posix() for path in PACKAGE.rglob("*.py") if "liggghts" in path.read_text()]
    allowed = re.compile(r"^engines/(__init__|liggghts\w*)\.py$")
    assert [p for p in spelled if not allowed.match(p)] == []


def test_run_folder_file_names_only_in_the_run_folder():
    names = re.compile(r"manifest\.json|statepoint\.json|com\.txt|sweep\.json")
    spelled = [path.relative_to(PACKAGE).as_posix() for path in PACKAGE.rglob("*.py") if names.search(path.read_text())]
    assert spelled == ["io/runfolder.py"]


def test_no_module_is_long():
    long = {path.relative_to(PACKAGE).as_posix(): n for path in PACKAGE.rglob("*.py")
            if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert long == {}


def test_the_analysis_side_does_not_load_lammps():
    code = ("import sys, lmpgran, lmpgran.report, lmpgran.plot, lmpgran.paper, lmpgran.analysis.profiles; "
            "from lmpgran import engines; engines.get('lammps'); lmpgran.StatePoint(); "
            "print(sorted(m for m in sys.modules if m == 'lammps' or m.startswith('lammps.') or m == 'matplotlib.pyplot'))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
