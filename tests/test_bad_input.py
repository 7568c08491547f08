"""Every sub-command, given bad input, prints one line naming what is wrong and exits 2 — never a traceback.

Bad arguments, missing files, a folder that is not a run, a damaged sweep folder and a damaged
dump, for generate, run, sweep, status, report, jump, analyze, movie and snapshot.  In-process through
``cli.main`` (fast), and a few through ``python -m lmpgran`` as a user runs it.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from lmpgran import cli

#: Placeholder in the cases for the repository's tests/data.
DATA = "{data}"
REPO_DATA = Path(__file__).resolve().parent / "data"


def _folders(tmp_path):
    """A non-run folder, a damaged sweep folder, a run folder without outputs, bad files."""
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "notes.txt").write_text("not a run\n")
    damaged = tmp_path / "root" / "damaged"
    damaged.mkdir(parents=True)
    (damaged / "sweep.json").write_text('{"name": "damaged", "run_ids": [')
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "statepoint.json").write_text('{"gamma": 2.0}\n')
    (tmp_path / "bad.toml").write_text("name = \n")
    (tmp_path / "unknown.toml").write_text('name = "u"\n[base]\nwobble = 3\n')
    (tmp_path / "big_seed.toml").write_text('name = "s"\n[base]\nengine = "liggghts"\nseed = 2000000\n')
    (tmp_path / "log.lammps").write_text("LAMMPS (22 Jul 2025)\nunits cgs\nrun 100\n")
    frames = (REPO_DATA / "bed2d.lammpstrj").read_text().splitlines(keepends=True)
    (tmp_path / "cut.lammpstrj").write_text("".join(frames[: len(frames) // 2 + 3]) + "1 1 0.5")
    (tmp_path / "a_file").write_text("x\n")
    (tmp_path / "empty.xyz").touch()
    (tmp_path / "text.dcd").write_bytes((REPO_DATA / "bed2d.lammpstrj").read_bytes())  # a text dump, not a DCD
    (tmp_path / "text.xtc").write_bytes((REPO_DATA / "bed2d.lammpstrj").read_bytes())
    lines = (REPO_DATA / "pour.lammpstrj").read_text().splitlines()
    k = [i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS")][3] + 1
    lines[k] = " ".join(lines[k].split()[:4] + ["nan"] + lines[k].split()[5:])  # one z of step 3000
    (tmp_path / "nan.lammpstrj").write_text("\n".join(lines) + "\n")
    return tmp_path


CASES = [
    # (sub-command and arguments, a fragment the one line must hold)
    (["generate", "--gamma", "abc"], "gamma"),
    (["generate", "--gamma", "-1"], "gamma = -1"),
    (["generate", "--engine", "gromacs"], "engine"),
    (["generate", "--n-particles", "2", "--columns", "4"], "n_particles"),
    # what only one engine needs, refused where the engine is chosen
    (["generate", "--engine", "liggghts", "--seed", "2000000", "-o", "{tmp}/in.liggghts"], "seed = 2000000: must be ≤"),
    (["run", "--engine", "liggghts", "--relax-friction", "static", "-o", "{tmp}/run"], "relax_friction = 'static'"),
    (["sweep", "{tmp}/big_seed.toml", "--root", "{tmp}/sweeps"], "seed = 2000000"),
    (["generate", "--spec", "{tmp}/missing.toml"], "missing.toml"),
    (["generate", "-o", "{tmp}/no/such/dir/in.lammps"], "no/such/dir"),
    (["generate", "--dump-every", "x"], "dump-every"),
    (["run", "--gamma", "0"], "gamma = 0"),
    (["run", "--spec", "{tmp}/bad.toml"], "bad.toml"),
    (["run", "--target-error", "2"], "target_error"),
    (["run", "--frobnicate"], "frobnicate"),
    (["sweep", "{tmp}/missing.toml"], "missing.toml"),
    (["sweep", "no_such_preset"], "no_such_preset"),
    (["sweep", "{tmp}/bad.toml"], "TOML"),
    (["sweep", "{tmp}/unknown.toml"], "wobble"),
    (["sweep", "--workers", "0"], "workers"),
    (["sweep", "--replicas", "0"], "replicas"),
    (["sweep", "--checkpoint-every", "-2"], "checkpoint"),
    (["sweep", "--root", "{tmp}/a_file"], "a_file"),
    (["status", "{tmp}/missing"], "missing"),
    (["status", "{tmp}/plain"], "not a sweep folder"),
    (["status", "{tmp}/root/damaged"], "damaged"),
    (["status"], "sweep_dir"),
    (["report", "--replicas", "0"], "replicas"),
    (["report", "--workers", "-1"], "workers"),
    (["report", "--root", "{tmp}/a_file"], "a_file"),
    (["jump", "--gamma", "-1"], "gamma"),
    (["jump", "--cycles", "0"], "cycles"),
    (["jump", "--waveform", "square"], "square"),
    (["analyze", "{tmp}/missing.lammpstrj"], "missing.lammpstrj"),
    (["analyze", "{tmp}/plain"], "not an lmpgran run folder"),
    (["analyze", "{tmp}/bare"], "bare"),
    (["analyze", "{tmp}/plain", f"{DATA}/bed2d.lammpstrj"], "not both"),
    (["analyze", "{tmp}/cut.lammpstrj", "-o", "{tmp}/out"], "cut.lammpstrj"),
    (["analyze", "{tmp}/log.lammps", "-o", "{tmp}/out"], "log.lammps: line 1: not a LAMMPS dump: first line 'LAMMPS"),
    (["analyze", "{tmp}/empty.xyz", "-o", "{tmp}/out"], "empty.xyz: the file is empty"),
    (["analyze", "{tmp}/text.dcd", "-o", "{tmp}/out"], "text.dcd: MDAnalysis cannot read it as .dcd"),
    (["analyze", "{tmp}/text.xtc", "-o", "{tmp}/out"], "text.xtc: MDAnalysis cannot read it as .xtc"),
    (["analyze", "{tmp}/nan.lammpstrj", "-o", "{tmp}/out"], "step 3000): 1 of 40 particles have a z position that"),
    (["analyze", f"{DATA}/liggghts_binary.bin", "-o", "{tmp}/out"], "--names id,type,x,y,z"),
    (["analyze", f"{DATA}/liggghts_binary.bin", "--names", "id,,x", "-o", "{tmp}/out"], "names = 'id,,x'"),
    (["analyze", f"{DATA}/liggghts_binary.bin", "--names", "id,x", "-o", "{tmp}/out"], "2 column names for 9 values"),
    (["analyze", f"{DATA}/bed2d.lammpstrj", "--dedupe", "middle", "-o", "{tmp}/out"], "dedupe"),
    (["analyze", f"{DATA}/bed2d.lammpstrj", "--layer-width", "-1", "-o", "{tmp}/out"], "layer-width"),
    (["analyze", f"{DATA}/bed2d.lammpstrj", "--axis", "w", "-o", "{tmp}/out"], "axis"),
    (["analyze", f"{DATA}/bed2d.lammpstrj", "--floor", "low", "-o", "{tmp}/out"], "floor"),
    (["analyze", f"{DATA}/bed2d.lammpstrj", "--floor-series", "{tmp}/missing.txt", "-o", "{tmp}/out"], "missing.txt"),
    (["analyze"], "DUMP|RUN_DIR"),
    (["movie", "{tmp}/plain", "-o", "{tmp}/bed.gif"], "not an lmpgran run folder"),
    (["movie", "{tmp}/missing", "-o", "{tmp}/bed.gif"], "no such run folder"),
    (["movie", "{tmp}/bare", "-o", "{tmp}/bed.gif"], "run it with --dump-every N"),
    (["movie", "{tmp}/bare", "-o", "{tmp}/bed.avi"], "a movie ends in .gif or .mp4"),
    (["movie", "{tmp}/bare", "--every", "0"], "every"),
    (["snapshot", "{tmp}/plain", "-o", "{tmp}/bed.png"], "not an lmpgran run folder"),
    (["nonsense"], "nonsense"),
]


@pytest.mark.parametrize(("argv", "fragment"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_is_one_line_and_exit_2(argv, fragment, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing a case might write lands in the repository
    tmp = _folders(tmp_path)
    argv = [a.replace("{tmp}", str(tmp)).replace(DATA, str(REPO_DATA)) for a in argv]
    try:
        status = cli.main(argv)
    except SystemExit as done:  # argparse's own errors
        status = done.code
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("usage:")
             and not line.startswith(" ")]
    assert status == 2, err
    assert "Traceback" not in err
    assert len(lines) == 1 and lines[0].startswith("lmpgran: error: "), err
    assert fragment.replace("{tmp}", str(tmp)) in lines[0], lines[0]
    assert not (tmp / "out" / "profile.csv").exists()  # nothing half-written looks finished


@pytest.mark.parametrize("argv", [["analyze", "{tmp}/plain"], ["status", "{tmp}/root/damaged"],
                                  ["sweep", "--replicas", "x"], ["analyze", "{tmp}/empty.xyz"],
                                  ["analyze", "{tmp}/text.dcd"]])
def test_bad_input_through_the_command(argv, tmp_path):
    tmp = _folders(tmp_path)
    done = subprocess.run([sys.executable, "-m", "lmpgran", *[a.replace("{tmp}", str(tmp)) for a in argv]], check=False,
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len([line for line in done.stderr.splitlines() if line.startswith("lmpgran: error: ")]) == 1


@pytest.mark.parametrize("argv", [
    ["generate", "--engine", "liggghts", "--seed", "2000000", "-o", "{tmp}/in.liggghts"],
    ["run", "--engine", "liggghts", "--seed", "2000000", "-o", "{tmp}/run"],
    ["sweep", "{tmp}/big_seed.toml", "--root", "{tmp}/sweeps"],
])
def test_an_engine_refuses_before_anything_is_written(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tmp = _folders(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    assert cli.main([a.replace("{tmp}", str(tmp)) for a in argv]) == 2
    assert capsys.readouterr().err.startswith("lmpgran: error: seed = 2000000: must be ≤ 1499982 for engine")
    assert sorted(tmp_path.rglob("*")) == before
