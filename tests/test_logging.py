"""The library logs and prints nothing; the command line decides where its records go (``-q``, ``-v``)."""

from __future__ import annotations

import ast
import logging
import subprocess
import sys
from pathlib import Path

import pytest

import lmpgran
from lmpgran import cli
from lmpgran.cli import parser as cli_parser
from lmpgran.driver import sweep
from lmpgran.driver.pool import WorkerPool
from lmpgran.paper import study

PACKAGE = Path(lmpgran.__file__).parent
#: A real run of a few cycles: 60 discs, 10 cycles of vibration.
TINY = {"n_particles": 60, "columns": 4, "cycles": 10, "transient_cycles": 4, "block_cycles": 2}


def test_no_print_in_the_library_outside_the_command_line():
    printing = []
    for path in PACKAGE.rglob("*.py"):
        if path.relative_to(PACKAGE).parts[0] == "cli":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
                printing.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert printing == []


@pytest.fixture
def silenced():
    """lmpgran's loggers silenced, as a user of the API would silence them."""
    logger = logging.getLogger("lmpgran")
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    yield
    logger.setLevel(level)


def test_a_sweep_and_a_run_through_the_api_write_nothing_when_logging_is_silenced(tmp_path, capfd, silenced):
    spec = sweep.SweepSpec("quiet", TINY, {"gamma": [2.5]})
    (outcome,) = lmpgran.run_sweep(spec, tmp_path, executor=lmpgran.LocalPool(1), progress=False)
    again = lmpgran.run(outcome.statepoint, outcome.run_dir, lmpgran.RunOptions(reuse=True), progress=False)
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")
    assert outcome.status is lmpgran.Outcome.FINISHED and outcome.status == "finished"
    assert again.reused and again.status == "finished"
    assert again.dump_every is None and again.checkpoint_every == lmpgran.RunOptions().checkpoint_every


def test_what_a_run_does_is_logged_not_printed(tmp_path, capfd, caplog):
    spec = sweep.SweepSpec("said", TINY, {"gamma": [2.5]})
    (outcome,) = lmpgran.run_sweep(spec, tmp_path, executor=lmpgran.LocalPool(1), progress=False)
    with caplog.at_level(logging.DEBUG, logger="lmpgran"):
        lmpgran.run(outcome.statepoint, outcome.run_dir, lmpgran.RunOptions(reuse=True), progress=False)
    assert [(r.name, r.levelno) for r in caplog.records] == [("lmpgran.driver.runner", logging.DEBUG)]
    assert caplog.records[0].getMessage() == f"run {outcome.statepoint.run_id}: finished already, reused"
    assert capfd.readouterr() == ("", "")


def test_a_workers_log_records_reach_the_parents_handlers(caplog):
    pool = WorkerPool(1)
    try:
        with caplog.at_level(logging.INFO, logger="lmpgran"):
            pool.submit(logging.getLogger("lmpgran.driver.runner").warning, "from worker %s", "one").result()
            pool.submit(logging.getLogger("lmpgran.driver.runner").debug, "below the level").result()
    finally:
        pool.shutdown()
    assert [(r.name, r.levelname, r.getMessage()) for r in caplog.records] == [
        ("lmpgran.driver.runner", "WARNING", "from worker one")]


def test_a_killed_worker_leaks_no_semaphore(tmp_path):
    """A worker killed while its run shows a bar: the pool replaces it and nothing is reported leaked at exit."""
    script = tmp_path / "kill_worker.py"
    script.write_text('''
import os, signal, time
from lmpgran import progress
from lmpgran.driver.pool import WorkerPool
from lmpgran.errors import WorkerDied

def busy():
    with progress.bar(False, total=3, unit="cycle"):
        time.sleep(30)

if __name__ == "__main__":
    pool = WorkerPool(1)
    doomed = pool.submit(busy)
    while not pool.busy:
        time.sleep(0.05)
    time.sleep(1.0)
    os.kill(next(iter(pool.busy)), signal.SIGSEGV)
    try:
        doomed.result()
    except WorkerDied as err:
        print(err)
    print(pool.submit(os.getpid).result() > 0)
    pool.shutdown()
''')
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["worker killed by SIGSEGV", "True"]
    assert "leaked" not in done.stderr and "resource_tracker" not in done.stderr, done.stderr


@pytest.mark.parametrize("argv", [["sweep"], ["run"], ["generate"], ["jump"], ["report"], ["status", "runs/x"],
                                  ["analyze", "d"], ["movie", "r"], ["snapshot", "r"]],
                         ids=lambda argv: argv[0])
def test_every_sub_command_takes_q_and_v_before_it_or_after_it(argv):
    parser = cli.build_parser()
    assert vars(cli_parser.parse(parser, argv))["quiet"] is False
    assert cli_parser.parse(parser, [*argv, "-q"]).quiet and cli_parser.parse(parser, ["-q", *argv]).quiet
    assert cli_parser.parse(parser, [*argv, "-vv"]).verbose == 2 and cli_parser.parse(parser, ["-v", *argv]).verbose


def test_q_and_v_together_are_one_line_of_bad_input(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(["sweep", "-q", "-v"])
    assert stop.value.code == 2
    assert capsys.readouterr().err == "lmpgran: error: argument -v/--verbose: not allowed with argument -q/--quiet\n"


@pytest.mark.parametrize(("quiet", "verbose", "shown"), [(False, 0, ["warning", "info"]), (True, 0, ["warning"]),
                                                          (False, 1, ["warning", "info", "debug"])])
def test_the_command_line_writes_records_as_one_line_on_stderr(capsys, quiet, verbose, shown):
    logger = logging.getLogger("lmpgran.driver.runner")
    with cli.logging_to_stderr(cli.log_level(quiet, verbose)):
        logger.warning("warning")
        logger.info("info")
        logger.debug("debug")
    out, err = capsys.readouterr()
    assert out == "" and err == "".join(f"lmpgran: {word}\n" for word in shown)
    assert not logging.getLogger("lmpgran").handlers  # the handler lives only while the command runs


def test_the_help_names_the_figures_the_report_writes(capsys):
    with pytest.raises(SystemExit):
        cli.main(["report", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    named = [Path(name).stem for name in study.FIGURES]
    assert len(named) == len(set(named)) >= 12 and all(f"{stem}," in text or f"{stem} and" in text for stem in named)
    assert "figures 1–6" not in text
