"""Contact models: closed forms, and contact time / restitution against LAMMPS collisions."""

import contextlib
import math

import numpy as np
import pytest

from lmpgran.engines import lammps_env
from lmpgran.io import lammps_output
from lmpgran.model.contact import DEFAULT_STIFFNESS, ContactModel
from lmpgran.model.params import StatePoint

MASS, DIAMETER = 4.188e-3, 0.2
R = DIAMETER / 2


def model(name, damping=500.0):
    return ContactModel(name, DEFAULT_STIFFNESS[name], damping, 0.5, 0.5)


def test_hooke_closed_form():
    m = model("hooke", damping=300.0)
    m_eff = MASS / 2
    c = m.collision(m_eff, 30.0)
    omega = math.sqrt(m.stiffness / m_eff - 150.0**2)
    assert c.contact_time == pytest.approx(math.pi / omega)
    assert c.restitution == pytest.approx(math.exp(-150.0 * math.pi / omega))


def test_hertz_undamped_matches_closed_form():
    m = model("hertz", damping=0.0)
    c = m.collision(MASS / 2, 40.0)
    assert c.restitution == pytest.approx(1.0, abs=1e-6)
    assert c.contact_time == pytest.approx(m.elastic_contact_time(MASS / 2, 40.0), rel=1e-5)
    assert c.max_overlap == pytest.approx((5 * MASS / 2 * 40.0**2 / (4 * m.stiffness)) ** 0.4, rel=1e-5)


def test_hertz_contact_time_falls_with_speed():
    m = model("hertz")
    slow, fast = m.collision(MASS / 2, 10.0), m.collision(MASS / 2, 100.0)
    assert fast.contact_time < slow.contact_time
    assert fast.contact_time / slow.contact_time == pytest.approx(10 ** -0.2, rel=0.05)


def _collide_in_lammps(tmp_path, contact, wall, speed, dt):
    """Head-on collision of two discs (or one disc and the floor) in LAMMPS, no gravity.

    Returns (contact time in s, restitution)."""
    gap = 0.01 * DIAMETER
    lines = [
        "units cgs", "dimension 2", "boundary f f p", "atom_style sphere", "atom_modify map array",
        "comm_modify vel yes", "region box block -1 1 -1 1 -0.1 0.1 units box", "create_box 1 box",
    ]
    if wall:
        lines += [f"create_atoms 1 single 0 {-1 + R + gap} 0 units box"]
    else:
        lines += [f"create_atoms 1 single {-R - gap / 2} 0 0 units box", f"create_atoms 1 single {R + gap / 2} 0 0 units box"]
    lines += [
        f"set type 1 diameter {DIAMETER}", f"set type 1 mass {MASS}",
        "pair_style granular", f"pair_coeff * * {contact.lammps_coeffs(R / 2)}",
        "neighbor 0.02 bin", "fix integ all nve/sphere disc", "fix plane all enforce2d", f"timestep {dt}",
    ]
    if wall:
        lines += [
            f"fix floor all wall/gran granular {contact.lammps_coeffs(R)} yplane -1 NULL",
            "unfix plane", "fix plane all enforce2d",
            f"velocity all set 0 {-speed} 0 units box",
            "variable gap equal y[1]-(-1)-" + str(R), "variable vn equal vy[1]",
        ]
    else:
        # disc 1 moves right (+v/2), disc 2 left (-v/2)
        lines += [
            "group left id 1", "group right id 2",
            f"velocity left set {speed / 2} 0 0 units box", f"velocity right set {-speed / 2} 0 0 units box",
            "variable gap equal x[2]-x[1]-" + str(DIAMETER), "variable vn equal vx[2]-vx[1]",
        ]
    n_steps = int(6 * gap / speed / dt + 3 * 1e-3 / dt)
    lines += ["fix trace all ave/time 1 1 1 v_gap v_vn file trace.txt", f"run {n_steps}"]
    with lammps_env.open_lammps(log_path=tmp_path / "log.lammps") as lmp, contextlib.chdir(tmp_path):
        lmp.commands_list(lines)
    _steps, values, _ = lammps_output.read_ave_time(tmp_path / "trace.txt")
    gap_t, vn = values[:, 0], values[:, 1]
    touching = gap_t < 0
    assert touching.any() and not touching[-1], "the collision must start and end inside the run"
    v_in, v_out = abs(vn[0]), abs(vn[-1])
    return touching.sum() * dt, v_out / v_in


@pytest.mark.parametrize("name", ["hertz", "hooke"])
@pytest.mark.parametrize("wall", [False, True], ids=["particle", "wall"])
def test_collision_matches_lammps(tmp_path, name, wall):
    contact = model(name)
    speed = 30.0
    predicted = contact.collision(MASS if wall else MASS / 2, speed)
    dt = predicted.contact_time / 2000
    t_c, e = _collide_in_lammps(tmp_path, contact, wall, speed, dt)
    assert t_c == pytest.approx(predicted.contact_time, rel=0.01)
    assert e == pytest.approx(predicted.restitution, rel=0.01)
    # a wall has m_eff = m: the same coefficients give a lower restitution than between discs
    if wall:
        assert predicted.restitution < contact.collision(MASS / 2, speed).restitution


@pytest.mark.slow
@pytest.mark.parametrize("restitution, speed", [(0.8, 30.0), (0.5, 60.0)])
@pytest.mark.parametrize("wall", [False, True], ids=["particle", "wall"])
def test_a_material_collides_in_lammps_with_the_restitution_asked_for(tmp_path, restitution, speed, wall):
    """hertz/material (E = 5e6 Ba, ν = 0.3): LAMMPS's rebound speed over approach speed is the e asked for, and the
    contact lasts as the model's collision says."""
    sp = StatePoint(youngs_modulus=5e6, poisson_ratio=0.3, restitution=restitution, diameter=DIAMETER, mass=MASS)
    predicted = sp.contact.collision(MASS if wall else MASS / 2, speed, R if wall else R / 2)
    t_c, e = _collide_in_lammps(tmp_path, sp.contact, wall, speed, predicted.contact_time / 1000)
    assert e == pytest.approx(restitution, rel=0.02)
    assert t_c == pytest.approx(predicted.contact_time, rel=0.02)


def test_lammps_coefficients_scale_hertz_by_effective_radius():
    m = model("hertz")
    assert m.lammps_normal_stiffness(R / 2) == pytest.approx(m.stiffness / math.sqrt(R / 2))
    assert model("hooke").lammps_normal_stiffness(R) == DEFAULT_STIFFNESS["hooke"]
    assert np.isclose(m.elastic_force(1e-3), m.stiffness * 1e-3**1.5)


@pytest.mark.parametrize("name, stiffness", [("hooke", 2e5), ("hertz", 1e6), ("hertz", 1e8)])
def test_damping_for_restitution_gives_that_restitution(name, stiffness):
    from lmpgran.model.contact import damping_for_restitution

    model = ContactModel(name, stiffness, 0.0, 0.5, 0.5)
    gamma_n = damping_for_restitution(model, 2.094e-3, 40.0, 0.7)
    assert ContactModel(name, stiffness, gamma_n, 0.5, 0.5).collision(2.094e-3, 40.0).restitution == pytest.approx(0.7, abs=1e-8)
    if name == "hooke":  # e = exp(−γ_n·t_c/2) with t_c = π/sqrt(K/m − γ_n²/4): solved for γ_n
        ln_e = math.log(0.7)
        assert gamma_n == pytest.approx(2 * abs(ln_e) * math.sqrt(stiffness / 2.094e-3) / math.sqrt(math.pi**2 + ln_e**2))
    with pytest.raises(ValueError, match="restitution"):
        damping_for_restitution(model, 2.094e-3, 40.0, 1.0)
