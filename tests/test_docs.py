"""The documentation builds without a warning (Sphinx, MyST, numpydoc), and its API page is the public API."""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import lmpgran

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_api_page_documents_every_public_name():
    text = (DOCS / "api.md").read_text()
    documented = set(re.findall(r"^\.\. auto\w+:: lmpgran\.(\w+)", text, flags=re.MULTILINE))
    assert documented == set(lmpgran.__all__)


def test_docs_build_without_warnings(tmp_path):
    out = tmp_path / "html"
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           "-d", str(tmp_path / "doctrees"), str(DOCS), str(out)],
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-8000:]
    assert not done.stderr.strip(), done.stderr[-8000:]
    for page in ("index", "api", "tutorial", "sweeps", "paper"):
        assert (out / f"{page}.html").is_file(), page
    assert 'id="lmpgran.run_sweep"' in (out / "api.html").read_text()


def test_the_cost_table_and_its_summary_are_generated_from_the_recorded_measurements():
    """docs/errors.md's cost table and the paragraph under it are what bench_convergence prints for its records."""
    root = DOCS.parent
    text = (DOCS / "errors.md").read_text(encoding="utf-8")
    for marker, flag in (("COST TABLE", "--table"), ("COST SUMMARY", "--summary")):
        done = subprocess.run([sys.executable, str(root / "benchmarks" / "bench_convergence.py"), flag,
                               str(DOCS / "data" / "convergence_cost.jsonl")], capture_output=True, text=True, check=False)
        assert done.returncode == 0, done.stderr
        shown = re.search(rf"<!-- {marker} -->\n(.*)\n<!-- /{marker} -->", text, flags=re.DOTALL)
        assert shown and shown.group(1) == done.stdout.strip(), marker


def test_the_estimator_page_is_drawn_from_its_record():
    """docs/estimator.md is what docs/estimator.py draws from the measurements in docs/data/estimator.jsonl."""
    spec = importlib.util.spec_from_file_location("estimator_study", DOCS / "estimator.py")
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    records = study.read_record(DOCS / "data" / "estimator.jsonl")
    assert {(r["profile"], r["T_f/D"], r["hold"], r["blocks"], r["rule"]) for r in records} == \
        {(kind, t, hold, blocks, rule) for kind, t, _mu, hold, blocks in study.cases() for rule in study.RULES}
    assert (DOCS / "estimator.md").read_text(encoding="utf-8") == study.page(records)


def test_the_calibration_page_holds_its_record():
    """docs/calibration.md's result section is what docs/calibration_result.py makes of the committed record."""
    import importlib.util
    import json

    path = Path(__file__).resolve().parent.parent / "docs" / "calibration_result.py"
    spec = importlib.util.spec_from_file_location("calibration_result", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    record = json.loads(module.RECORD.read_text())
    page = module.PAGE.read_text()
    assert module.render(page, record) == page
    assert record["parameter"] == "damping" and not record["met"] and record["interval"][0] < record["value"]
