"""Templates: complete inputs, StrictUndefined, and the `lmp` executable runs them."""

import hashlib
import itertools
import subprocess
import sys

import jinja2
import pytest
from helpers import lmp_executable

from lmpgran import engines
from lmpgran.engines import render
from lmpgran.model.params import StatePoint


def test_render_is_pure_and_complete():
    sp = StatePoint(gamma=2.0, waveform="triangle")
    text = engines.render_input(sp)
    assert text == engines.render_input(sp)
    for needle in ("pair_style      granular", "damping mass_velocity", "wall/gran/region", "fix             plane all enforce2d",
                   f"timestep        {sp.timestep}", "fix             relax_halt"):
        assert needle in text
    sine = engines.render_input(sp.replace(waveform="sine"))
    assert f"wiggle y {sp.amplitude} {sp.period}" in sine


def test_partial_top_layer_is_placed():
    text = engines.render_input(StatePoint(n_particles=10, columns=4))
    assert text.count("create_atoms    1 single") == 2


def test_strict_undefined(tmp_path, monkeypatch):
    (tmp_path / "bad.lmp.j2").write_text("units {{ missing }}\n")
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(tmp_path)), undefined=jinja2.StrictUndefined)
    with pytest.raises(jinja2.UndefinedError):
        env.get_template("bad.lmp.j2").render()
    assert render.environment().undefined is jinja2.StrictUndefined


def test_the_environment_is_built_once_and_keeps_its_compiled_templates():
    assert render.environment() is render.environment()
    engines.render_input(StatePoint())
    compiled = render.environment().get_template(engines.get("lammps").template)
    engines.render_input(StatePoint(gamma=3.0))
    assert render.environment().get_template(engines.get("lammps").template) is compiled


#: SHA-256 of the commands (comment lines left out) of every input :func:`_command_digest` renders, per engine.
#: While an engine lists other template texts in ``same_commands_templates`` (whose checkpoints it resumes), its
#: templates must write exactly these commands; a change of commands empties that list and updates this pin.
COMMANDS = {"lammps": "bbb30a1d483333bd6c7ff9a2a287a133b737d1a0511f9dba4364b50d5fe373ea",
            "liggghts": "ccb8ed5f8455ad124d3087d5ad77d5d6ff01300c72c163e7727883bad825326d"}


def _command_digest(name):
    """Over both waveforms, both contact laws, 2D and 3D (and LAMMPS's two relaxations), five kinds of input each:
    plain, with a dump and checkpoints, resumed after and within the transient, converging."""
    engine, digest = engines.get(name), hashlib.sha256()
    for waveform, (model, damping), (dimension, n), relax in itertools.product(
            ("sine", "triangle"), (("hertz", 2500.0), ("hooke", 500.0)), ((2, 40), (3, 64)),
            ("contact", "static") if name == "lammps" else ("contact",)):
        sp = StatePoint(engine=name, waveform=waveform, contact_model=model, damping=damping, dimension=dimension,
                        n_particles=n, relax_friction=relax)
        for options in ({}, {"dump_every": 100, "checkpoint_every": 2},
                        {"checkpoint_every": 2, "resume_step": 4 * sp.block_steps},
                        {"checkpoint_every": 1, "resume_step": sp.block_steps},
                        {"checkpoint_every": 2, "converging": True, "checkpoint_at_end": True}):
            for text in (engine.render(sp, **options), *engine.companion_files(sp).values()):
                digest.update("\n".join(line for line in text.splitlines()
                                         if not line.lstrip().startswith("#")).encode())
    return digest.hexdigest()


@pytest.mark.parametrize("name", engines.NAMES)
def test_checkpoints_of_templates_with_the_same_commands_resume(name):
    engine = engines.get(name)
    assert engine.resumes_from(engine.template_hash())
    assert not engine.resumes_from("0" * 64) and not engine.resumes_from(None)
    if engine.same_commands_templates:
        assert all(engine.resumes_from(sha) for sha in engine.same_commands_templates)
        assert _command_digest(name) == COMMANDS[name]


def test_template_ships_with_the_package():
    assert (render.template_dir() / engines.get("lammps").template).is_file()
    assert len(engines.get("lammps").template_hash()) == 64


@pytest.mark.slow
@pytest.mark.parametrize("waveform", ["triangle", "sine"])
def test_generated_input_runs_with_lmp(tmp_path, waveform):
    lmp = lmp_executable()
    assert lmp, "the lammps wheel installs the lmp command (beside python, or on PATH)"
    generated = tmp_path / "in.lammps"
    subprocess.run(
        [sys.executable, "-m", "lmpgran", "generate", "--gamma", "2", "--waveform", waveform, "--cycles", "12",
         "--transient-cycles", "2", "--block-cycles", "5", "-o", str(generated)],
        check=True, capture_output=True, text=True,
    )
    done = subprocess.run([lmp, "-in", "in.lammps", "-nocite", "-screen", "none"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    log = (tmp_path / "log.lammps").read_text()
    assert not any(line.startswith("ERROR") for line in log.splitlines())
    assert log.count("Loop time") >= 4
    assert (tmp_path / "layers_mean.txt").read_text().count("\n") > 10


@pytest.mark.slow
def test_engine_runs_what_lmp_runs(tmp_path):
    # the engine splits the relaxation and the vibration into chunks (to show progress, and to stop at a
    # checkpoint): the trajectory must be the one `lmp -in` runs from the same input, to the last bit
    lmp = lmp_executable()
    args = ["--gamma", "2.5", "--cycles", "4", "--transient-cycles", "2", "--block-cycles", "1"]
    subprocess.run([sys.executable, "-m", "lmpgran", "generate", *args, "-o", str(tmp_path / "in.lammps")],
                   check=True, capture_output=True, text=True)
    done = subprocess.run([lmp, "-in", "in.lammps", "-nocite", "-screen", "none"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    subprocess.run([sys.executable, "-m", "lmpgran", "run", *args, "-q", "-o", str(tmp_path / "engine")],
                   check=True, capture_output=True, text=True)
    for name in ("relax.txt", "layers_mean.txt", "com.txt"):
        assert (tmp_path / "engine" / name).read_text() == (tmp_path / name).read_text(), name
    steps = int((tmp_path / "relax.txt").read_text().split()[1])
    assert steps > StatePoint().relax_check_every  # the relaxation ran more than one chunk
