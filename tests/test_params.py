"""StatePoint: defaults, validation naming the parameter, canonical JSON and run ids."""

import math

import pytest

from lmpgran.model.params import ParameterError, StatePoint


def test_defaults_are_the_papers():
    sp = StatePoint()
    assert (sp.n_particles, sp.columns, sp.diameter, sp.mass, sp.gravity, sp.frequency) == (100, 4, 0.2, 4.188e-3, 981.0, 20.0)
    assert sp.sample_every == 100
    assert sp.omega == pytest.approx(40 * math.pi)
    assert sp.mu0 == 25


@pytest.mark.parametrize("gamma, a_over_d", [(1.2, 0.373), (4.0, 1.24)])
def test_amplitude_matches_paper(gamma, a_over_d):
    # the paper: A/D = 0.373 at Γ = 1.2 and 1.24 at Γ = 4
    assert StatePoint(gamma=gamma).amplitude / 0.2 == pytest.approx(a_over_d, abs=0.003)


def test_one_and_one_point_zero_hash_alike():
    assert StatePoint(gamma=2).run_id == StatePoint(gamma=2.0).run_id
    assert StatePoint(cycles=200.0).run_id == StatePoint(cycles=200).run_id
    assert StatePoint(gamma=2).run_id != StatePoint(gamma=2.5).run_id


def test_canonical_json_round_trip():
    sp = StatePoint(gamma=3.0, waveform="triangle", seed=7)
    again = StatePoint.from_json(sp.canonical_json())
    assert again == sp and again.run_id == sp.run_id
    assert sp.canonical_json() == again.canonical_json()


def test_resolved_defaults_are_stored():
    sp = StatePoint()
    assert sp.timestep is not None and sp.stiffness is not None and sp.box_height is not None
    # the automatic timestep puts a whole number of samples in a period
    samples = sp.period / (sp.timestep * sp.sample_every)
    assert samples == pytest.approx(round(samples), abs=1e-9)
    # an explicit value equal to the automatic one is the same run
    assert StatePoint(timestep=sp.timestep).run_id == sp.run_id


@pytest.mark.parametrize(
    "changes, name",
    [
        ({"gamma": -1}, "gamma"),
        ({"gamma": 0}, "gamma"),
        ({"columns": 0}, "columns"),
        ({"n_particles": 3, "columns": 4}, "n_particles"),
        ({"diameter": 0}, "diameter"),
        ({"waveform": "square"}, "waveform"),
        ({"contact_model": "jkr"}, "contact_model"),
        ({"timestep": 1e-4}, "timestep"),
        ({"box_height": 1.0}, "box_height"),
        ({"transient_cycles": 300}, "transient_cycles"),
        ({"cycles": 2.5}, "cycles"),
        ({"gamma": "two"}, "gamma"),
        ({"damping": 1e6}, "damping"),
    ],
)
def test_bad_input_names_the_parameter(changes, name):
    with pytest.raises(ParameterError) as info:
        StatePoint(**changes)
    assert info.value.parameter == name
    assert str(info.value).startswith(f"{name} = ")


def test_unknown_parameter_is_refused_by_name():
    with pytest.raises(ParameterError) as info:
        StatePoint.from_dict({"gama": 2})
    assert info.value.parameter == "gama"


def test_timestep_limit_is_t_c_over_20():
    sp = StatePoint()
    t_c = min(c.contact_time for c in sp.collisions().values())
    StatePoint(timestep=t_c / 20.5)
    with pytest.raises(ParameterError, match="t_c/20"):
        StatePoint(timestep=t_c / 19.5)


def test_run_ids_are_pinned():
    """The default StatePoint's and the quickstart's run ids, as every release since they were published
    has made them: a refactoring that changes them would orphan every run folder users have."""
    from lmpgran.driver import sweep

    assert StatePoint().run_id == "f4fb09b7dea1c829"
    assert [sp.run_id for sp in sweep.builtin_spec().statepoints()] == [
        "28b042c846c2f87f", "72d880261420ab5c", "d058bf5fdbb41220", "6993035aaccc8662",
        "c48edf9084bbaa6d", "50fe63c5b8f7304e", "60f9117e416473bc"]
