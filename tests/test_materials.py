"""Materials: the hertz/material contact (Young's modulus, Poisson's ratio, restitution) in the StatePoint, its
collision, each engine's input, and real collisions in LAMMPS and LIGGGHTS that give back the restitution asked for."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from helpers import needs_liggghts

from lmpgran import cli, engines, report
from lmpgran.engines import liggghts_env, liggghts_params
from lmpgran.engines.liggghts import materials
from lmpgran.errors import ParameterError
from lmpgran.model import contact
from lmpgran.model.contact import HertzMaterial
from lmpgran.model.params import StatePoint

MATERIAL = {"youngs_modulus": 5e6, "poisson_ratio": 0.3, "restitution": 0.8}
MASS, DIAMETER = 4.188e-3, 0.2
R = DIAMETER / 2


def material(**changes):
    return StatePoint(**{**MATERIAL, **changes})


# --------------------------------------------------------------------------- the StatePoint


def test_a_material_implies_the_hertz_material_law_and_leaves_the_spring_out():
    sp = material()
    assert sp.contact_model == "hertz/material" and sp.contact.law is contact.MODELS["hertz/material"]
    assert (sp.stiffness, sp.damping, sp.tangential_damping_ratio) == (None, None, None)
    values = json.loads(sp.canonical_json())
    assert values["youngs_modulus"] == 5e6 and values["restitution"] == 0.8
    assert not {"stiffness", "damping", "tangential_damping_ratio", "poisson_ratio"} & set(values)
    assert StatePoint.from_json(sp.canonical_json()) == sp
    assert sp.replace(gamma=3.0).contact_model == "hertz/material"
    assert material(contact_model="hertz/material").run_id == sp.run_id  # naming the implied law changes nothing
    assert material(restitution=0.7).run_id != sp.run_id and material(poisson_ratio=0.25).run_id != sp.run_id


def test_the_spring_and_dashpot_stays_the_default_and_keeps_its_run_ids():
    sp = StatePoint()
    assert (sp.contact_model, sp.stiffness, sp.damping, sp.tangential_damping_ratio) == ("hertz", 1e6, 2500.0, 0.5)
    assert sp.youngs_modulus is None and sp.restitution is None
    assert sp.run_id == "f4fb09b7dea1c829"  # the id runs had before materials existed
    assert StatePoint(contact_model="hooke", damping=500.0).run_id == "93d71bdf1f73a636"
    assert StatePoint(damping=2500.0, stiffness=1e6, contact_model="hertz").run_id == sp.run_id
    assert sp.replace(contact_model="hooke").stiffness == contact.MODELS["hooke"].default_stiffness


@pytest.mark.parametrize("changes, message", [
    ({"stiffness": 1e6}, r"^stiffness = 1000000\.0: is not a parameter of contact_model = 'hertz/material' .*not both$"),
    ({"damping": 500.0}, r"^damping = 500\.0: is not a parameter of contact_model = 'hertz/material'"),
    ({"tangential_damping_ratio": 0.5}, r"^tangential_damping_ratio = 0\.5: is not a parameter"),
    ({"contact_model": "hertz"}, r"^youngs_modulus = 5000000\.0: is not a parameter of contact_model = 'hertz'"),
    ({"contact_model": "hooke"}, r"^youngs_modulus = 5000000\.0: is not a parameter of contact_model = 'hooke'"),
    ({"restitution": None}, r"^restitution = None: is needed by contact_model = 'hertz/material'"),
    ({"youngs_modulus": None}, r"^youngs_modulus = None: is needed by contact_model = 'hertz/material'"),
    ({"restitution": 0.0}, r"^restitution = 0\.0: must be > 0 and ≤ 1$"),
    ({"restitution": 1.01}, r"^restitution = 1\.01: must be > 0 and ≤ 1$"),
    ({"youngs_modulus": -5e6}, r"^youngs_modulus = -5000000\.0: must be > 0 \(dyn/cm² = Ba"),
    ({"poisson_ratio": 0.5}, r"^poisson_ratio = 0\.5: must be > -1 and < 0\.5$"),
    ({"poisson_ratio": -1.0}, r"^poisson_ratio = -1\.0: must be > -1 and < 0\.5$"),
])
def test_one_description_or_the_other_never_both(changes, message):
    with pytest.raises(ParameterError, match=message):
        material(**changes)


def test_the_statepoint_checks_its_description_without_an_engine():
    """Both descriptions given is the StatePoint's to refuse (no engine consulted); ν < 0 only LIGGGHTS refuses."""
    with pytest.raises(ParameterError):
        StatePoint(engine="no_such_engine", stiffness=1e6, restitution=0.8, youngs_modulus=5e6)
    engines.check(material(poisson_ratio=-0.2))
    for sp in (material(engine="liggghts", poisson_ratio=-0.2), StatePoint(engine="liggghts", poisson_ratio=-0.2)):
        with pytest.raises(ParameterError, match=r"^poisson_ratio = -0\.2: must be ≥ 0 for engine = 'liggghts'"):
            engines.check(sp)
    engines.check(StatePoint(engine="liggghts", contact_model="hooke", damping=500.0, poisson_ratio=-0.2))  # no ν


@pytest.mark.parametrize("argv, fragment", [
    (["run", "--stiffness", "1e6", "--youngs-modulus", "5e6", "--restitution", "0.8"], "stiffness = 1000000.0"),
    (["generate", "--damping", "500", "--restitution", "0.8", "--youngs-modulus", "5e6"], "damping = 500.0"),
    (["run", "--restitution", "1.5", "--youngs-modulus", "5e6"], "restitution = 1.5"),
    (["generate", "--restitution", "0.8"], "youngs_modulus = None"),
    (["generate", "--poisson-ratio", "0.6"], "poisson_ratio = 0.6"),
])
def test_bad_combinations_on_the_command_line_are_one_line_and_exit_2(argv, fragment, tmp_path, capsys,
                                                                       monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main([*argv, "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and fragment in err and "Traceback" not in err
    assert not any(tmp_path.iterdir())  # nothing written


# --------------------------------------------------------------------------- the law


@pytest.mark.parametrize("restitution", [0.3, 0.8, 0.95])
def test_the_material_law_gives_its_restitution_at_every_speed_and_mass(restitution):
    model = material(restitution=restitution).contact
    for m_eff, r_eff in ((MASS / 2, R / 2), (MASS, R)):
        for speed in (3.0, 30.0, 300.0):
            assert model.collision(m_eff, speed, r_eff).restitution == pytest.approx(restitution, abs=1e-6)


def test_an_elastic_material_collision_is_hertzs_with_the_effective_modulus():
    model = material(restitution=1.0).contact
    e_star = 5e6 / (2 * (1 - 0.3**2))
    stiffness = 4 / 3 * e_star * math.sqrt(R / 2)  # K of two discs, R_eff = R/2
    hit = model.collision(MASS / 2, 40.0, R / 2)
    assert hit.restitution == pytest.approx(1.0, abs=1e-6)
    assert hit.contact_time == pytest.approx(contact.hertz_contact_time(stiffness, MASS / 2, 40.0), rel=1e-5)
    assert hit.max_overlap == pytest.approx((5 * MASS / 2 * 40.0**2 / (4 * stiffness)) ** 0.4, rel=1e-5)
    assert model.elastic_force(1e-3, R / 2) == pytest.approx(stiffness * 1e-3**1.5)


def test_the_run_prints_the_materials_contact_times_and_steps_by_them():
    sp = material()
    hits = sp.collisions()
    assert {kind: round(hit.restitution, 6) for kind, hit in hits.items()} == {"particle": 0.8, "wall": 0.8}
    shortest = min(hit.contact_time for hit in hits.values())
    assert shortest / 60 < sp.timestep <= shortest / contact.STEPS_PER_CONTACT
    with pytest.raises(ParameterError, match=r"^timestep = 0\.0001: must be ≤ t_c/20"):
        material(timestep=1e-4)


def test_the_tangential_damping_is_liggghtss_for_the_material():
    """γ_t/γ_n = sqrt(S_t/S_n) in LIGGGHTS's hertz (S_t = 8G*a, S_n = 2E*a): what LAMMPS's x_γt is given."""
    for nu in (0.0, 0.3, 0.45):
        e_star, g_star = 1 / (2 * (1 - nu**2)), 1 / (4 * (2 - nu) * (1 + nu))
        assert HertzMaterial.tangential_damping_ratio(nu) == pytest.approx(math.sqrt(8 * g_star / (2 * e_star)))


def test_each_engine_writes_the_material():
    sp = material()
    lammps = engines.render_input(sp)
    coeffs = ("hertz/material 5000000.0 0.8 0.3 damping coeff_restitution tangential mindlin NULL "
              f"{HertzMaterial.tangential_damping_ratio(0.3)!r} 0.5")
    assert f"pair_coeff      * * {coeffs}\n" in lammps
    assert lammps.count(f"granular {coeffs} ") >= 2  # the side walls and the floor
    mapped = liggghts_params.liggghts_contact(sp.contact, sp.mass, sp.radius, sp.poisson_ratio, 10.0)
    assert (mapped.normal_model, mapped.tangential, mapped.restitution) == ("hertz", "history", None)
    assert mapped.value("youngsModulus") == (5e6, 5e6) and mapped.value("poissonsRatio") == (0.3, 0.3)
    assert mapped.value("coefficientRestitution") == (0.8,) * 4 and mapped.value("coefficientFriction") == (0.5,) * 4
    liggghts = engines.render_input(material(engine="liggghts"))
    for line in mapped.commands():
        assert line in liggghts
    # relax_friction = "static": the material's tangential spring already holds the lattice
    static = engines.render_input(material(relax_friction="static"))
    assert "linear_history" not in static and f"pair_coeff      * * {coeffs}\n" in static


# --------------------------------------------------------------------------- real collisions


LIGGGHTS_COLLISION = """units cgs
atom_style granular
atom_modify map array
dimension 2
boundary f f p
newton off
communicate single vel yes
region box block -1 1 -1 1 -0.5 0.5 units box
create_box 2 box
create_atoms 1 single 0.0 {y1} 0.0 units box
create_atoms 1 single 0.5 {y2} 0.0 units box
create_atoms 1 single 0.5 {y3} 0.0 units box
set type 1 diameter {diameter}
set type 1 mass {mass}
soft_particles yes
{materials}
pair_style gran model {model} tangential {tangential}
pair_coeff * *
neighbor 0.02 bin
neigh_modify delay 0
timestep {dt}
fix floor all wall/gran model {model} tangential {tangential} primitive type 2 yplane 0.0
fix integrate all nve/sphere
fix plane all enforce2d
group one id 1
group two id 2
group three id 3
velocity one set 0.0 -{speed} 0.0 units box
velocity two set 0.0 -{half} 0.0 units box
velocity three set 0.0 {half} 0.0 units box
run {steps}
variable v1 equal vy[1]
variable v2 equal vy[2]
variable v3 equal vy[3]
print "after ${{v1}} ${{v2}} ${{v3}}" file after.txt screen no
"""


def _collide_in_liggghts(tmp_path: Path, sp: StatePoint, speed: float) -> dict[str, float]:
    """A disc dropped onto the floor at ``speed``, and two discs meeting at ``speed``, no gravity, in LIGGGHTS with
    the StatePoint's materials: the rebound speed over the approach speed of each."""
    contact_map = materials(sp)  # the engine's own mapping of the StatePoint, as a run uses it
    t_c = min(hit.contact_time for hit in sp.collisions().values())
    dt = t_c / 500
    text = LIGGGHTS_COLLISION.format(
        y1=sp.radius + 1e-4, y2=0.6, y3=0.6 - sp.diameter - 1e-4, diameter=sp.diameter, mass=sp.mass, speed=speed,
        half=speed / 2, materials="\n".join(contact_map.commands()), model=contact_map.normal_model,
        tangential=contact_map.tangential, dt=dt, steps=round(4 * t_c / dt))
    (tmp_path / "in.collide").write_text(text)
    process = liggghts_env.start("in.collide", tmp_path)
    out = process.stdout.read()
    assert process.wait() == 0, out[-2000:]
    v1, v2, v3 = map(float, (tmp_path / "after.txt").read_text().split()[1:])
    return {"wall": v1 / speed, "particle": (v2 - v3) / speed}


@pytest.mark.slow
@needs_liggghts
@pytest.mark.parametrize("restitution, speed", [(0.8, 30.0), (0.5, 60.0)])
def test_liggghts_collisions_give_the_restitution_asked_for(tmp_path, restitution, speed):
    sp = material(engine="liggghts", restitution=restitution)
    measured = _collide_in_liggghts(tmp_path, sp, speed)
    assert measured == {"wall": pytest.approx(restitution, rel=0.02), "particle": pytest.approx(restitution, rel=0.02)}


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["lammps", pytest.param("liggghts", marks=needs_liggghts)])
def test_a_bed_of_a_material_runs_in_each_engine(engine, tmp_path, capsys):
    """``lmpgran run --restitution 0.8 --youngs-modulus 5e6 --poisson-ratio 0.3`` on a small bed: it runs, prints the
    material's contact (e = 0.800 between discs and against the floor) and its profile's fit."""
    argv = ["run", "--engine", engine, "--restitution", "0.8", "--youngs-modulus", "5e6", "--poisson-ratio", "0.3",
            "--cycles", "20", "--transient-cycles", "5", "--block-cycles", "5", "--n-particles", "40",
            "-o", str(tmp_path / "run"), "-q"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert out.count(", e = 0.800, ") == 2
    sp = StatePoint.from_json((tmp_path / "run" / "statepoint.json").read_text())
    assert sp == material(engine=engine, cycles=20, transient_cycles=5, block_cycles=5, n_particles=40)
    table, _ = report.summarize([tmp_path / "run"])
    assert 0.0 < table["T_f [cm]"].iloc[0] < 1.0 and f"{table['T_f [cm]'].iloc[0]:.4g}" in out
