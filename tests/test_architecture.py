"""The house rules of docs/architecture.md, checked: who may import whom (every import, read from the syntax
tree, and what a StatePoint really loads), where engine names and file names are spelled, how long a module
may be, and that the analysis side runs without LAMMPS."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "lmpgran"
#: Package → the packages it may import (lower layers only), at import time or at call time alike.
ALLOWED = {
    "errors": set(),
    "model": {"errors"},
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


def _module_name(path):
    """The dotted name of a module of the package (``lmpgran.model.params``; a package's ``__init__`` is the package)."""
    parts = ("lmpgran", *path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _absolute(node, module, is_package):
    """The module an ``ImportFrom`` names, relative imports (``from . import x``, ``from ..io import y``) resolved."""
    if not node.level:
        return node.module
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def imports_of(source, module="lmpgran.x", is_package=False):
    """Every lmpgran module a source imports: ``import``, ``from … import`` (relative ones resolved) and
    ``importlib.import_module("…")`` with a literal name, wherever they are (module level, functions, classes,
    ``if TYPE_CHECKING`` blocks: :func:`ast.walk` visits every node of the tree)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            name = _absolute(node, module, is_package)
            if name == "lmpgran":
                found.extend(f"lmpgran.{a.name}" for a in node.names)
            elif name and name.startswith("lmpgran."):
                found.append(name)
        elif isinstance(node, ast.Import):
            found.extend(a.name for a in node.names if a.name == "lmpgran" or a.name.startswith("lmpgran."))
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and node.args[0].value.startswith("lmpgran")):
            found.append(node.args[0].value)
    return found


def test_the_import_reader_sees_every_import():
    source = textwrap.dedent("""
        import lmpgran.io.dump
        from lmpgran import engines
        def f():
            from lmpgran.driver import runner
            import importlib
            return importlib.import_module("lmpgran.report")
        class C:
            def g(self):
                from ..analysis import fits
                from . import contact
                from .. import plot
        if TYPE_CHECKING:
            from lmpgran.paper.study import x
    """)
    assert sorted(imports_of(source, "lmpgran.model.params")) == [
        "lmpgran.analysis", "lmpgran.driver", "lmpgran.engines", "lmpgran.io.dump", "lmpgran.model",
        "lmpgran.paper.study", "lmpgran.plot", "lmpgran.report"]
    assert imports_of("from . import params", "lmpgran.model", is_package=True) == ["lmpgran.model"]


@pytest.mark.parametrize(("path", "package"), list(_modules()), ids=lambda v: str(v).split("lmpgran/")[-1])
def test_imports_go_down_the_layers(path, package):
    if package in ("__init__", "__main__"):
        return  # the public API and the entry point may import anything, lazily
    allowed = ALLOWED[package] | {package}
    for name in imports_of(path.read_text(), _module_name(path), path.name == "__init__.py"):
        parts = name.split(".")
        target = parts[1] if len(parts) > 1 else "lmpgran"
        if target == "__version__":
            continue
        assert target in allowed, f"{path.relative_to(PACKAGE)} ({package}) imports {name}"


def test_a_statepoint_loads_nothing_above_the_model():
    """What loads, not what is written: a StatePoint made in a fresh interpreter loads no engine, no io, no jinja2."""
    code = ("import sys; from lmpgran.model.params import StatePoint; StatePoint(); "
            "StatePoint(engine='liggghts', waveform='triangle', contact_model='hooke', damping=500.0); "
            "print(sorted(m for m in sys.modules if m.startswith(('lmpgran.engines', 'lmpgran.io', 'jinja2'))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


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
