"""The README shows what the commands print now: the quickstart's table, the error line, the analysis of a dump,
the quickstart's parameters, the estimator's numbers and the report's figures, each compared with what the code
prints or writes."""

from __future__ import annotations

import itertools
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from lmpgran.driver import specs

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
ESTIMATOR_RECORD = ROOT / "docs" / "data" / "estimator.jsonl"

#: Relative tolerance of a value of the quickstart's table.  The runs are seeded, so a rerun on one machine is bit
#: for bit the same (two runs of the quickstart here wrote byte-identical results.csv, com.txt and fit.json); on
#: another machine only floating point can differ (libm, the CPU's kernels in numpy and the fit's linear algebra),
#: which moves a value printed to 4 significant digits by at most one unit in its last digit: at most 1e-3 of
#: the value.  A difference beyond that is a real one (another trajectory, another fit), and the README is wrong.
QUICKSTART_RTOL = 1e-3


def _shown(command: str) -> list[str]:
    """The lines of the README's code block that starts with ``$ <command>`` (that line left out)."""
    blocks: list[list[str]] = []
    inside = False
    for line in README.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            inside = not inside
            if inside:
                blocks.append([])
        elif inside:
            blocks[-1].append(line)
    for lines in blocks:
        if lines and lines[0] == f"$ {command}":
            return lines[1:]
    raise AssertionError(f"README.md has no code block that starts with '$ {command}'")


def _table(lines: list[str]) -> tuple[list[str], list[list[str]]]:
    """(column names, rows of values) of the results table among ``lines`` (from its header up to 'errors:').

    The table is right-aligned, so a column's name ends where its values end (names may hold spaces).
    """
    start = next(i for i, line in enumerate(lines) if line.split()[:1] == ["Gamma"])
    end = next(i for i, line in enumerate(lines) if line.startswith("errors:"))
    header, body = lines[start], lines[start + 1:end]
    ends = [m.end() for m in re.finditer(r"\S+", body[0])]
    spans = list(zip([0, *ends[:-1]], ends))
    names = [header[begin:stop].strip() for begin, stop in spans]
    return names, [[line[begin:stop].strip() for begin, stop in spans] for line in body]  # flag cells may be empty


def _value(cell: str) -> float | str:
    """A table cell as a number, or as its text (the flag columns)."""
    try:
        return float(cell)
    except ValueError:
        return cell


def _readme_table() -> dict[str, list]:
    """The README's quickstart table: {column name: values (numbers, or text in the flag columns)}."""
    names, rows = _table(_shown("python -m lmpgran sweep"))
    return {name: [_value(row[i]) for row in rows] for i, name in enumerate(names)}


@pytest.mark.slow
def test_the_quickstart_prints_the_readmes_table(tmp_path):
    """``python -m lmpgran sweep`` in an empty folder prints the README's table, value by value to QUICKSTART_RTOL,
    and every other line the README shows."""
    done = subprocess.run([sys.executable, "-m", "lmpgran", "sweep"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=1800, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    printed = done.stdout.splitlines()
    shown = _shown("python -m lmpgran sweep")
    names, rows = _table(printed)
    shown_names, shown_rows = _table(shown)
    assert names == shown_names
    assert len(rows) == len(shown_rows)
    for row, shown_row in zip(rows, shown_rows):
        assert len(row) == len(shown_row) == len(names)
        for name, value, expected in zip(names, map(_value, row), map(_value, shown_row)):
            same = value == expected if isinstance(expected, str) or isinstance(value, str) else math.isclose(
                value, expected, rel_tol=QUICKSTART_RTOL)
            assert same, f"Γ = {row[0]}, {name}: printed {value}, README {expected}"
    start = next(i for i, line in enumerate(shown) if line.split()[:1] == ["Gamma"])
    end = next(i for i, line in enumerate(shown) if line.startswith("errors:"))
    rest = [line for line in shown[:start] + shown[end:] if line.strip() and line != "…"]
    assert all(line in printed for line in rest), [line for line in rest if line not in printed]
    assert [line for line in printed if line in rest] == rest  # in the README's order


def test_the_readmes_statements_hold_on_its_table():
    """T_f rises with Γ, R² ≥ 0.99, μ/(μ0 D) within 0.98–1.10, Fermi beats Boltzmann by 10× or more in χ²_ν."""
    table = _readme_table()
    text = " ".join(README.read_text(encoding="utf-8").split())
    assert ("T_f rises with Γ, every Fermi fit has R² ≥ 0.99, μ/(μ0 D) stays within 0.98–1.10, and the Fermi fit "
            "beats the Boltzmann fit by a factor of 10 or more in χ²_ν") in text
    t_f, gamma = table["T_f [cm]"], table["Gamma"]
    assert gamma == sorted(gamma) and all(b > a for a, b in itertools.pairwise(t_f))
    assert min(table["R2 Fermi"]) >= 0.99
    assert 0.98 <= min(table["mu/(mu0 D)"]) and max(table["mu/(mu0 D)"]) <= 1.10
    assert all(b >= 10 * f for f, b in zip(table["chi2r Fermi"], table["chi2r Boltzmann"]))


def test_the_quickstart_is_the_sweep_the_readme_describes():
    """N = 100 discs, Ω = 4, a sine floor at f = 20 Hz, Γ = 1.2 … 4.0, 150 cycles each, in 13 blocks."""
    text = " ".join(README.read_text(encoding="utf-8").split())
    assert ("runs the paper's Fig. 2 set: N = 100 discs, Ω = 4 columns, a sine floor at f = 20 Hz, Γ = 1.2 … 4.0, "
            "150 cycles each") in text
    points = specs.builtin_spec().statepoints()
    assert [p.gamma for p in points] == _readme_table()["Gamma"]
    assert {(p.n_particles, p.columns, p.waveform, p.frequency, p.cycles, p.dimension) for p in points} == \
        {(100, 4, "sine", 20.0, 150, 2)}
    shown = _shown("python -m lmpgran sweep")
    blocks = {(p.cycles - p.transient_cycles) // p.block_cycles for p in points}
    assert any(f"fit over its {b} blocks" in line for line in shown for b in blocks)


def test_bad_input_prints_the_readmes_line():
    done = subprocess.run([sys.executable, "-m", "lmpgran", "run", "--gamma", "-1"], capture_output=True, text=True,
                          check=False, timeout=120)
    assert done.returncode == 2
    assert done.stderr.splitlines() == _shown("python -m lmpgran run --gamma -1")
    assert done.stdout == ""


def test_analyze_prints_the_readmes_lines(tmp_path):
    """The README's analysis of tests/data/pour.lammpstrj, run as it is written (from a folder holding tests/data)."""
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "data").symlink_to(ROOT / "tests" / "data")
    command = "python -m lmpgran analyze tests/data/pour.lammpstrj --skip-frames 1 -o pour/"
    done = subprocess.run([sys.executable, *command.split()[1:]], cwd=tmp_path, capture_output=True, text=True,
                          check=False, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    printed = done.stdout.splitlines()
    shown = [line for line in _shown(command) if line != "…"]
    assert [line for line in printed if line in shown] == shown, done.stdout
    assert all((tmp_path / "pour" / name).is_file() for name in ("profile.csv", "fit.json", "profile.png"))


def test_the_estimators_numbers_are_its_records():
    """'within X % of the truth, ±1σ covering it in A–B % of trials' from docs/data/estimator.jsonl (13 blocks)."""
    records = [json.loads(line) for line in ESTIMATOR_RECORD.read_text(encoding="utf-8").splitlines() if line.strip()]
    ours = [r for r in records if r["rule"].startswith("lmpgran") and r["blocks"] >= 13]
    bias = max(abs(r["bias"]) for r in ours) * 100
    low, high = (f(r["coverage"] for r in ours) * 100 for f in (min, max))
    text = " ".join(README.read_text(encoding="utf-8").split())
    assert (f"within {bias:.1f} % of the truth, ±1σ covering it in {low:.0f}–{high:.0f} % of trials with 13 or more "
            "blocks") in text


def test_the_readme_names_the_figures_the_report_writes():
    """The figure files named in the README are those of the committed quick report (what the report wrote)."""
    written = {p.name for p in (ROOT / "docs" / "report_quick").glob("fig*.png")}
    named = set(re.findall(r"`(fig\d+[\w]*\.png)`", README.read_text(encoding="utf-8")))
    ranges = re.findall(r"`fig(\d+)\.png` … `fig(\d+)\.png`", README.read_text(encoding="utf-8"))
    for first, last in ranges:
        named |= {f"fig{i}.png" for i in range(int(first), int(last) + 1)}
    assert named == written
