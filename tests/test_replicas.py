"""Replicas: independent realizations of a state point, their ensemble table, and bad input."""

import filecmp
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from helpers import SHORT

from lmpgran import errors
from lmpgran.analysis import ensemble
from lmpgran.driver import runner, sweep
from lmpgran.driver.options import RunOptions
from lmpgran.engines import liggghts_params
from lmpgran.model import params
from lmpgran.model.params import ParameterError, StatePoint


def lmpgran(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "lmpgran", *args], capture_output=True, text=True, cwd=cwd, timeout=600,
                          check=False)


def test_replica_zero_is_the_run_it_always_was():
    sp = StatePoint(gamma=2.0)
    assert sp.replica == 0 and sp.run_seed == sp.seed
    assert '"replica"' not in sp.canonical_json()  # run ids of existing runs do not change


def test_replicas_have_their_own_ids_and_seeds():
    base = StatePoint(gamma=2.0)
    replicas = [base.replace(replica=r) for r in range(4)]
    assert len({r.run_id for r in replicas}) == 4
    assert len({r.run_seed for r in replicas}) == 4
    assert {r.point_id for r in replicas} == {base.run_id}
    assert all(1 <= r.run_seed <= liggghts_params.LIGGGHTS_MAX_SEED for r in replicas)
    assert base.replace(replica=2).run_seed == StatePoint(gamma=2.0, replica=2).run_seed  # deterministic


def test_spec_replicas_expand_each_point():
    spec = sweep.parse_spec({"name": "r", "replicas": 3, "base": dict(SHORT), "grid": {"gamma": [1.5, 2.5]}})
    points = spec.statepoints()
    assert [(p.gamma, p.replica) for p in points] == [(1.5, 0), (1.5, 1), (1.5, 2), (2.5, 0), (2.5, 1), (2.5, 2)]
    assert [p.gamma for p in spec.with_replicas(1).statepoints()] == [1.5, 2.5]


@pytest.mark.parametrize("value", [0, -2, 1.5, "4", True])
def test_bad_replica_counts_name_the_key(value):
    with pytest.raises(ParameterError, match="^replicas = "):
        sweep.parse_spec({"name": "r", "replicas": value, "grid": {"gamma": [2.0]}})


def test_bad_replicas_on_the_command_line_is_one_line(tmp_path):
    done = lmpgran("sweep", "--replicas", "0", "--root", str(tmp_path / "runs"), cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "lmpgran: error: --replicas = 0: must be an integer ≥ 1 (independent runs per state point)"]
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_two_replicas_differ_and_one_replica_twice_is_identical(tmp_path):
    """Real LAMMPS: different seeds give different trajectories; one seed gives the same files."""
    sp = StatePoint(gamma=2.0, **SHORT)
    other = sp.replace(replica=1)
    runs = {}
    for name, point in (("a", sp), ("a again", sp), ("b", other)):
        runs[name] = tmp_path / name.replace(" ", "_")
        runner.run(point, runs[name], RunOptions(checkpoint_every=None), progress=False)
    for out in ("layers_mean.txt", "com.txt"):
        assert filecmp.cmp(runs["a"] / out, runs["a again"] / out, shallow=False), out
        assert not filecmp.cmp(runs["a"] / out, runs["b"] / out, shallow=False), out
    com_a, com_b = (np.loadtxt(runs[k] / "com.txt") for k in ("a", "b"))
    assert np.abs(com_a[:, 1] - com_b[:, 1]).max() > 1e-3  # cm: not a rounding difference


def _replica_rows(rng, points, k, spread, within):
    rows = []
    for p, truth in enumerate(points):
        for r in range(k):
            rows.append({"point_id": f"p{p}", "run_id": f"p{p}r{r}", "Gamma": 1.0 + p, "replica": r,
                         "T_f [cm]": rng.normal(truth, spread), "T_f err [cm]": within,
                         "mu [cm]": 5.0, "mu err [cm]": 0.01, "waveform": "sine"})
    return pd.DataFrame(rows)


def test_aggregation_recovers_a_known_spread():
    rng = np.random.default_rng(0)
    spread, within, k = 0.02, 0.01, 8
    rows = _replica_rows(rng, [0.1, 0.2, 0.3] * 200, k, spread, within)
    table = ensemble.aggregate(rows)
    assert len(table) == 600 and (table["replicas"] == k).all()
    assert (table["T_f err within [cm]"] == within).all()
    # the between-replica standard error recovers spread/√K, and the ratio spread/within = 2
    assert table["T_f err [cm]"].mean() == pytest.approx(spread / np.sqrt(k), rel=0.05)
    assert np.median(table["T_f err ratio"]) == pytest.approx(spread / within, rel=0.1)
    # the intervals cover: |mean − truth| ≤ err in about 68 % (Student t with K − 1 = 7 dof: 66 %)
    truth = np.tile([0.1, 0.2, 0.3], 200)
    cover = np.mean(np.abs(table["T_f [cm]"] - truth) <= table["T_f err [cm]"])
    assert 0.60 <= cover <= 0.72
    assert table["mu [cm]"].iloc[0] == 5.0 and table["waveform"].iloc[0] == "sine"


def test_one_replica_keeps_the_run_row():
    rows = _replica_rows(np.random.default_rng(1), [0.2], 1, 0.0, 0.01)
    table = ensemble.aggregate(rows)
    assert table["replicas"].tolist() == [1]
    assert table["T_f err [cm]"].tolist() == [0.01] == table["T_f err within [cm]"].tolist()
    assert np.isnan(table["T_f err ratio"].iloc[0])
    assert table["T_f [cm]"].iloc[0] == rows["T_f [cm]"].iloc[0]


@pytest.mark.slow
def test_sweep_with_replicas_writes_both_tables_and_reuses_them(tmp_path):
    spec_file = tmp_path / "mini.toml"
    spec_file.write_text('name = "mini"\nreplicas = 2\n[base]\ncycles = 30\ntransient_cycles = 10\nblock_cycles = 5\n'
                         "[grid]\ngamma = [1.5, 2.5]\n")
    done = lmpgran("sweep", str(spec_file), "--replicas", "3", "--root", "runs", "-q", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    results = pd.read_csv(tmp_path / "runs/mini/results.csv")
    replicas = pd.read_csv(tmp_path / "runs/mini/replicas.csv")
    assert len(results) == 2 and len(replicas) == 6
    for column in ("replicas", "T_f [cm]", "T_f err [cm]", "T_f err within [cm]", "T_f err ratio"):
        assert column in results, column
    assert (results["replicas"] == 3).all()
    assert sorted(replicas["replica"]) == [0, 0, 1, 1, 2, 2]
    for g, group in replicas.groupby("Gamma"):
        row = results[results["Gamma"] == g].iloc[0]
        assert row["T_f [cm]"] == pytest.approx(group["T_f [cm]"].mean())
        assert row["T_f err [cm]"] == pytest.approx(group["T_f [cm]"].std(ddof=1) / np.sqrt(3))
    assert "between 3 replicas" in done.stdout
    again = lmpgran("sweep", str(spec_file), "--replicas", "3", "--root", "runs", "-q", cwd=tmp_path)
    assert "6 runs: 0 run, 0 resumed, 6 reused, 0 failed" in again.stdout
    analysed = lmpgran("analyze", *(str(p) for p in sorted((tmp_path / "runs/mini").glob("*/"))), "-o", "ana",
                       cwd=tmp_path)
    assert analysed.returncode == 0, analysed.stderr
    assert len(pd.read_csv(tmp_path / "ana/results.csv")) == 2


@pytest.mark.slow
def test_every_replica_seed_is_one_both_engines_take():
    """LAMMPS's and LIGGGHTS's Marsaglia generator refuses seeds above 900000000."""
    seeds = [StatePoint(seed=s, replica=r).run_seed for s in (1, 12345, liggghts_params.LIGGGHTS_MAX_SEED) for r in range(200)]
    assert max(seeds) <= liggghts_params.LIGGGHTS_MAX_SEED
    assert max(max(liggghts_params.liggghts_seeds(s)) for s in seeds) <= params.MARSAGLIA_MAX_SEED
    with pytest.raises(ParameterError, match="^seed = 900000000: must be in"):
        StatePoint(seed=900_000_000)


@pytest.mark.slow
def test_liggghts_replicas_run_and_differ(tmp_path):
    from lmpgran.engines import liggghts_env

    try:
        liggghts_env.executable()
    except errors.EngineUnavailableError:
        pytest.skip("LIGGGHTS is not installed")
    runs = []
    for r in (1, 2):
        sp = StatePoint(engine="liggghts", gamma=2.0, replica=r, **SHORT)
        runner.run(sp, tmp_path / str(r), RunOptions(checkpoint_every=None), progress=False)
        runs.append(tmp_path / str(r) / "samples.liggghts")
    assert runs[0].read_bytes() != runs[1].read_bytes()
