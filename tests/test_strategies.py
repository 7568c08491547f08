"""Waveforms and contact laws are registered strategies: each holds its own physics, the StatePoint looks it
up by name, the templates get data from it, and an engine refuses a law it lacks in one line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmpgran import engines
from lmpgran.engines import render
from lmpgran.engines.liggghts import LiggghtsEngine, floor_displacement
from lmpgran.errors import ParameterError
from lmpgran.model import contact, theory, waveforms
from lmpgran.model.params import StatePoint

AMPLITUDE, OMEGA = 0.12, 2 * math.pi * 20.0


def test_the_statepoint_looks_its_strategies_up_by_name():
    assert list(waveforms.WAVEFORMS) == ["sine", "triangle"] and list(contact.MODELS) == ["hertz", "hooke", "hertz/material"]
    sp = StatePoint(waveform="triangle", contact_model="hooke", damping=500.0)
    assert sp.waveform_model is waveforms.WAVEFORMS["triangle"]
    assert sp.contact.law is contact.MODELS["hooke"]
    assert sp.stiffness == contact.MODELS["hooke"].default_stiffness == 1.0e5
    assert StatePoint().stiffness == contact.MODELS["hertz"].default_stiffness == 1.0e6
    for field, value in (("waveform", "square"), ("contact_model", "jkr")):
        with pytest.raises(ParameterError, match=f"^{field} = '{value}': must be one of "):
            StatePoint(**{field: value})
    with pytest.raises(ValueError, match="^waveform = 'square': must be one of sine, triangle$"):
        theory.jump_height(2.0, waveform="square")


@pytest.mark.parametrize("name", list(waveforms.WAVEFORMS))
def test_a_waveforms_velocity_and_acceleration_are_its_positions_derivatives(name):
    wave = waveforms.WAVEFORMS[name]
    phase = np.linspace(0.05, 4 * math.pi, 997) + 1e-3  # away from the triangle's turns
    h = 1e-6
    numeric_v = (wave.position(AMPLITUDE, phase + h) - wave.position(AMPLITUDE, phase - h)) / (2 * h) * OMEGA
    numeric_a = (wave.velocity(AMPLITUDE, OMEGA, phase + h) - wave.velocity(AMPLITUDE, OMEGA, phase - h)) / (2 * h) * OMEGA
    away = np.abs(np.cos(phase)) > 1e-3
    assert np.allclose(wave.velocity(AMPLITUDE, OMEGA, phase)[away], numeric_v[away], rtol=1e-6, atol=1e-6)
    assert np.allclose(wave.acceleration(AMPLITUDE, OMEGA, phase)[away], numeric_a[away], rtol=1e-5, atol=1e-4)
    # the mean over whole periods, and the floor at rest at the start
    cycle = np.linspace(0, 2 * math.pi, 200_001)[:-1]
    assert np.mean(wave.position(AMPLITUDE, cycle)) == pytest.approx(wave.mean_position(AMPLITUDE), abs=1e-9)
    assert wave.position(AMPLITUDE, 0.0) == pytest.approx(0.0)


@pytest.mark.parametrize("name", list(waveforms.WAVEFORMS))
def test_a_waveforms_closed_forms_are_its_default_midpoint_sum(name):
    """Each waveform's closed-form (or integer) midpoint displacement equals the generic sum of its velocities."""
    wave = waveforms.WAVEFORMS[name]
    generic = waveforms.Waveform.midpoint_displacement
    for steps in (1, 333, 4200, 10_001):
        assert wave.midpoint_displacement(AMPLITUDE, 20.0, 1.19e-5, steps) == pytest.approx(
            generic(wave, AMPLITUDE, 20.0, 1.19e-5, steps), rel=1e-9, abs=1e-12)
    sp = StatePoint(engine="liggghts", waveform=name)
    assert floor_displacement(sp, 4 * sp.block_steps) == pytest.approx(float(sp.floor_position(4 * sp.block_steps)),
                                                                          abs=1e-7 * sp.amplitude)


@pytest.mark.parametrize(("name", "gamma"), [("sine", 2.0), ("sine", 3.0), ("triangle", 2.0), ("triangle", 3.0)])
def test_a_waveforms_takeoff_gives_its_closed_form_jump(name, gamma):
    apex = theory.integrated_jump(gamma, name, flights=100, transient=50)
    assert apex.mean_above_takeoff == pytest.approx(theory.jump_height(gamma, "takeoff", name), rel=1e-6)
    assert apex.mean_above_mean == pytest.approx(theory.jump_height(gamma, "plate_mean", name), rel=1e-6)


def test_the_templates_get_the_floor_as_data():
    for name, wave in waveforms.WAVEFORMS.items():
        sp = StatePoint(waveform=name)
        text = engines.render_input(sp)
        assert f"variable        floor_y equal {wave.position_formula(sp.amplitude, sp.period)}\n" in text
        assert ("wiggle" in text) == wave.harmonic
        assert all(seg.redefine_floor == (wave.harmonic and seg.start > 0) for seg in render.segments(sp))
        liggghts = engines.render_input(sp.replace(engine="liggghts"))
        assert f"floor_v equal {wave.velocity_formula(sp.amplitude, sp.frequency, f'(step-0.5)*{sp.timestep}')}\n" \
            in liggghts
        assert wave.description in liggghts
    for path in render.template_dir().iterdir():
        if path.name.endswith(".j2"):
            assert "sp.waveform ==" not in path.read_text() and "sp.contact_model ==" not in path.read_text()


@pytest.mark.parametrize("name", list(contact.DEFAULT_STIFFNESS))
def test_a_contact_laws_collision_is_its_force_integrated(name):
    """The law's own collision (Hooke's in closed form) against the generic integration of its elastic force."""
    law = contact.MODELS[name]
    model = contact.ContactModel(name, law.default_stiffness, 500.0, 0.5, 0.5)
    own = model.collision(2.094e-3, 40.0)
    integrated = contact.ContactLaw.collision(law, model, 2.094e-3, 40.0)
    assert own.contact_time == pytest.approx(integrated.contact_time, rel=1e-6)
    assert own.restitution == pytest.approx(integrated.restitution, rel=1e-6)
    assert own.max_overlap == pytest.approx(integrated.max_overlap, rel=1e-5)
    # the spring rate is the force's slope where the force equals the load
    load = 0.5
    overlap = {"hertz": (load / model.stiffness) ** (2 / 3), "hooke": load / model.stiffness}[name]
    slope = (model.elastic_force(overlap * (1 + 1e-6)) - model.elastic_force(overlap * (1 - 1e-6))) / (2e-6 * overlap)
    assert law.spring_rate(model, load) == pytest.approx(float(slope), rel=1e-6)
    assert model.lammps_coeffs(0.05).startswith(f"{name} {law.lammps_normal_stiffness(model, 0.05)!r} 500.0 ")


def test_an_engine_refuses_a_contact_law_it_lacks_in_one_line():
    for name in engines.NAMES:
        assert set(engines.get(name).contact_models) == set(contact.MODELS)

    class HertzOnly(LiggghtsEngine):
        contact_models = ("hertz",)

    with pytest.raises(ParameterError, match=r"^contact_model = 'hooke': LIGGGHTS has no such contact \(it has hertz\)$"):
        HertzOnly().validate(StatePoint(engine="liggghts", contact_model="hooke", damping=500.0))
    HertzOnly().validate(StatePoint(engine="liggghts"))


def test_the_engines_checks_build_their_messages_only_when_they_fail(monkeypatch):
    """A StatePoint whose checks pass asks no engine anything, and engines.check asks only its own engine."""
    made = []
    monkeypatch.setattr(engines, "_instance", lambda name: made.append(name) or _real_instance(name))
    StatePoint(target_error=0.05)
    assert made == []
    engines.check(StatePoint(target_error=0.05))
    assert made == ["lammps"]


_real_instance = engines._instance
