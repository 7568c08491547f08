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


def _docstrings(tree):
    """The string constants that are docstrings (of the module, its classes and functions)."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                yield first.value


def _string_constants(path):
    """(line, text) of every string constant of a module's code (its docstrings are not code)."""
    tree = ast.parse(path.read_text())
    docstrings = set(map(id, _docstrings(tree)))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
            yield node.lineno, node.value


def _run_folder_file_names():
    """A pattern matching the name of every file the run folder and the sweep folder name (their constants; a
    field such as ``{step}`` in one stands for any value)."""
    from lmpgran.io.runfolder import RunFolder, SweepFolder

    names = [value for cls in (RunFolder, SweepFolder) for key, value in vars(cls).items()
             if key.isupper() and isinstance(value, str)]
    return re.compile("|".join(re.sub(r"\\\{\w+\\\}", lambda _: r"[\w*{}]+", re.escape(name)) for name in names))


def test_run_folder_file_names_only_in_the_run_folder():
    names = _run_folder_file_names()
    spelled = [f"{path.relative_to(PACKAGE).as_posix()}:{line}: {text!r}" for path in PACKAGE.rglob("*.py")
               for line, text in _string_constants(path) if names.fullmatch(text)]
    assert [where for where in spelled if not where.startswith("io/runfolder.py:")] == []
    assert len(spelled) >= 22  # each constant once, in the run folder


def test_the_file_name_rule_reads_code_not_docstrings(tmp_path):
    module = tmp_path / "m.py"
    module.write_text('"""Writes fit.json."""\n\n\ndef f():\n    """Reads manifest.json."""\n    return "fit.json"\n')
    names = _run_folder_file_names()
    assert [text for _line, text in _string_constants(module) if names.fullmatch(text)] == ["fit.json"]
    assert names.fullmatch("restart.1200.bin") and names.fullmatch("restart.*.bin") and not names.fullmatch("x.csv")
    assert names.fullmatch("layers_mean.txt") and names.fullmatch("velocities_floor_z.txt")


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
