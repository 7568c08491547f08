"""One run: a StatePoint → a run folder, through LAMMPS's Python module, in-process.

The folder ``runs/<sweep>/<run-id>/`` ends up holding::

    statepoint.json   the resolved parameters (canonical JSON)
    in.lammps         the rendered input (runs unchanged with ``lmp -in in.lammps``)
    log.lammps        LAMMPS's log
    relax.txt         relaxation steps and the rest centre of mass z(0)
    layers_*.txt      layer counts per block, accumulated live by ``fix ave/chunk``
    com.txt           centre of mass, floor and lowest particle every sample
    dump.lammpstrj    only when a dump was asked for
    manifest.json     status (running → finished | failed), versions, timings

The input is executed as rendered; each ``run`` marked ``# lmpgran: chunked-run K``
is split into runs of K steps (``pre no post no`` after the first) so that a progress
bar can follow the cycles.  The split does not change the trajectory.

Only ``manifest.json`` with ``"status": "finished"`` marks a finished run; it and the
other files written by Python are written to a temporary name and renamed.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import platform
import re
import time
from dataclasses import dataclass
from pathlib import Path

from tqdm.auto import tqdm

from lmpgran import __version__, lammps_env, lammps_output, render
from lmpgran.params import StatePoint

MANIFEST = "manifest.json"
STATUS_RUNNING, STATUS_FINISHED, STATUS_FAILED = "running", "finished", "failed"
_CHUNK_MARK = re.compile(r"^#\s*lmpgran:\s*chunked-run\s+(\d+)\s*$")
_RUN_LINE = re.compile(r"^run\s+(\d+)\s*$")


class LammpsRunError(RuntimeError):
    """LAMMPS stopped with an error.

    Attributes
    ----------
    lammps_message : str
        LAMMPS's own error text.
    log_path : Path or None
        The run's ``log.lammps``.
    """

    def __init__(self, lammps_message, log_path=None):
        self.lammps_message = str(lammps_message).strip()
        self.log_path = Path(log_path) if log_path else None
        where = f" (log: {self.log_path})" if self.log_path else ""
        super().__init__(f"LAMMPS failed: {self.lammps_message}{where}")


class RelaxationError(LammpsRunError):
    """The bed was not still within ``relax_max_time``."""


@dataclass(frozen=True)
class Piece:
    """A slice of a rendered input: commands, or one long run to execute in chunks.

    Attributes
    ----------
    commands : str
        LAMMPS commands to execute as they are ('' for a run piece).
    run_steps : int
        Steps of the long run (0 for a commands piece).
    chunk_steps : int
        Steps per chunk of that run.
    """

    commands: str = ""
    run_steps: int = 0
    chunk_steps: int = 0


def split_input(text):
    """Split a rendered input at its ``chunked-run`` marks.

    Returns
    -------
    list of Piece
    """
    pieces, pending, chunk = [], [], None
    for line in text.splitlines():
        mark = _CHUNK_MARK.match(line.strip())
        if mark:
            chunk = int(mark.group(1))
            continue
        run = _RUN_LINE.match(line.strip())
        if chunk is not None and run:
            pieces.append(Piece(commands="\n".join(pending)))
            pieces.append(Piece(run_steps=int(run.group(1)), chunk_steps=chunk))
            pending, chunk = [], None
            continue
        pending.append(line)
    pieces.append(Piece(commands="\n".join(pending)))
    return [p for p in pieces if p.run_steps or p.commands.strip()]


def write_atomic(path, text):
    """Write text to ``path`` through a temporary file and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def read_manifest(run_dir):
    """The manifest of a run folder as a dict, or None if there is none (or it is unreadable)."""
    try:
        return json.loads((Path(run_dir) / MANIFEST).read_text())
    except (OSError, ValueError):
        return None


def is_finished(run_dir, sp: StatePoint | None = None):
    """Whether a run folder holds a finished run (of ``sp``, if given)."""
    manifest = read_manifest(run_dir)
    if not manifest or manifest.get("status") != STATUS_FINISHED:
        return False
    return sp is None or manifest.get("run_id") == sp.run_id


def _now():
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _execute(lmp, pieces, on_chunk):
    for piece in pieces:
        if not piece.run_steps:
            lmp.commands_string(piece.commands)
            continue
        done, first = 0, True
        while done < piece.run_steps:
            n = min(piece.chunk_steps, piece.run_steps - done)
            lmp.command(f"run {n} post no" if first else f"run {n} pre no post no")
            first = False
            done += n
            on_chunk(n, lmp)


def run(sp: StatePoint, run_dir, dump_every=None, progress=True, label=None):
    """Run one StatePoint in-process and leave a finished (or failed) run folder.

    Parameters
    ----------
    sp : StatePoint
    run_dir : str or Path
        Folder of this run (created if needed).  Files of an earlier attempt are
        overwritten.
    dump_every : int or None
        Also write a dump every so many steps of the vibration.
    progress : bool
        Show a progress bar over vibration cycles.
    label : str or None
        Text in front of the progress bar (default: Γ and the waveform).

    Returns
    -------
    dict
        The final manifest.

    Raises
    ------
    LammpsRunError
        LAMMPS stopped with an error (RelaxationError if the bed never came to rest);
        the manifest then says ``failed``.
    """
    run_dir = Path(run_dir).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    text = render.render(sp, dump_every=dump_every)
    write_atomic(run_dir / "statepoint.json", sp.canonical_json() + "\n")
    write_atomic(run_dir / "in.lammps", text)
    log_path = run_dir / "log.lammps"
    info = lammps_env.lammps_info()
    manifest = {
        "status": STATUS_RUNNING,
        "run_id": sp.run_id,
        "statepoint": sp.to_dict(),
        "lmpgran_version": __version__,
        "lammps": info,
        "template": {"name": render.BED_TEMPLATE, "sha256": render.template_hash()},
        "host": platform.node(),
        "pid": os.getpid(),
        "started": _now(),
        "dump_every": dump_every,
    }
    write_atomic(run_dir / MANIFEST, json.dumps(manifest, indent=2) + "\n")

    cycles_total = (sp.transient_blocks + sp.n_blocks) * sp.block_steps / sp.steps_per_cycle
    bar = tqdm(
        total=round(cycles_total),
        unit="cycle",
        desc=label or f"Γ={sp.gamma:g} {sp.waveform}",
        disable=not progress,
        leave=False,
    )
    steps_done = [0]

    def on_chunk(n_steps, lmp):
        steps_done[0] += n_steps
        bar.n = round(steps_done[0] / sp.steps_per_cycle)
        bar.refresh()

    timings = {}
    t_start = time.perf_counter()
    try:
        with contextlib.chdir(run_dir), lammps_env.open_lammps(log_path=log_path) as lmp:
            _execute(lmp, split_input(text), on_chunk)
    except lammps_env.LammpsUnavailableError:
        raise
    except Exception as err:  # noqa: BLE001 - LAMMPS raises plain Exception with its ERROR text
        message = str(err)
        kind = RelaxationError if "relax_cap" in message else LammpsRunError
        failure = kind(message, log_path)
        manifest.update(status=STATUS_FAILED, error=str(failure), finished=_now())
        write_atomic(run_dir / MANIFEST, json.dumps(manifest, indent=2) + "\n")
        raise failure from None
    finally:
        bar.close()
    timings["wall_s"] = time.perf_counter() - t_start

    relax = lammps_output.read_key_values(run_dir / "relax.txt")
    blocks = lammps_output.read_ave_chunk(run_dir / "layers_mean.txt")
    if len(blocks.steps) != sp.n_blocks:
        failure = LammpsRunError(f"expected {sp.n_blocks} blocks in layers_mean.txt, found {len(blocks.steps)}", log_path)
        manifest.update(status=STATUS_FAILED, error=str(failure), finished=_now())
        write_atomic(run_dir / MANIFEST, json.dumps(manifest, indent=2) + "\n")
        raise failure
    manifest.update(
        status=STATUS_FINISHED,
        finished=_now(),
        timings=timings,
        relaxation={
            "steps": int(relax["relax_steps"]),
            "time_s": relax["relax_steps"] * sp.timestep,
            "com_rest_cm": relax["com_rest"],
            "ke_ratio": relax["ke_ratio"],
        },
        vibration={
            "steps": (sp.transient_blocks + sp.n_blocks) * sp.block_steps,
            "cycles": cycles_total,
            "blocks": sp.n_blocks,
            "block_steps": sp.block_steps,
        },
        outputs=sorted(p.name for p in run_dir.iterdir() if not p.name.startswith(".")),
    )
    write_atomic(run_dir / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return manifest
