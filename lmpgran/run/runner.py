"""One run: a StatePoint → a run folder, through LAMMPS's Python module, in-process.

The folder ``runs/<sweep>/<run-id>/`` ends up holding::

    statepoint.json   the resolved parameters (canonical JSON)
    in.lammps         the rendered input (runs unchanged with ``lmp -in in.lammps``)
    in.resume.lammps  the input of the last resumed attempt, if any
    log.lammps        LAMMPS's log (resumed attempts append to it)
    relax.txt         relaxation steps and the rest centre of mass z(0)
    layers_*.txt      layer counts per block, accumulated live by ``fix ave/chunk``
    com.txt           centre of mass, floor and lowest particle every sample
    dump.lammpstrj    only when a dump was asked for
    manifest.json     state (see :mod:`lmpgran.io.runfolder`), attempts, versions, timings

The input is executed as rendered; each ``run`` marked ``# lmpgran: chunked-run K``
is split into runs of K steps (``pre no post no`` after the first) so that a progress
bar can follow the cycles.  The split does not change the trajectory.

A run holds the folder's lock while it runs.  Every ``checkpoint_every`` blocks LAMMPS
writes a restart file and the runner records it with the sizes of the output files;
an attempt that finds a checkpoint of the same run continues from it: output files
are cut back to the recorded sizes and the rest of the vibration runs from the restart
file.  Because the uninterrupted run also starts a new ``run`` (and, for the sine
floor, defines its ``wiggle`` fix anew) on every checkpoint step, a resumed run
repeats the uninterrupted one bit for bit on one process (tested for both waveforms).

Under ``mpiexec`` every rank runs the same LAMMPS commands; only rank 0 takes the
lock and writes files.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import mmap
import os
import platform
import re
import time
from dataclasses import dataclass
from pathlib import Path

from tqdm.auto import tqdm

from lmpgran import __version__
from lmpgran.engines import lammps_env, liggghts_env
from lmpgran.errors import EngineRunError, RelaxationError
from lmpgran.io import lammps_output, runfolder
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.params import ParameterError, StatePoint
from lmpgran.model.runlength import rendered_length, sampling_blocks, satisfies
from lmpgran.run import render

#: Default checkpoint interval, in blocks of vibration.
CHECKPOINT_EVERY = 5
#: Files the run appends to while vibrating, with the resume rule of each.
OUTPUTS = ("layers_mean.txt", "layers_floor.txt", "layers_lowest.txt", "com.txt", "dump.lammpstrj")
#: The same for a LIGGGHTS run: dumps, cut back to before the checkpoint's frame.
LIGGGHTS_OUTPUTS = ("samples.liggghts", "dump.liggghts")
#: (input, resumed input, log) file names per engine.
FILES = {"lammps": ("in.lammps", "in.resume.lammps", "log.lammps"),
         "liggghts": ("in.liggghts", "in.resume.liggghts", "log.liggghts")}
SCREEN = "screen.liggghts"
_LIGGGHTS_CHECKPOINT = re.compile(r"^lmpgran: checkpoint (\d+)\s*$")
_LIGGGHTS_THERMO = re.compile(r"^\s*(\d+)\s+\S+\s+\d+\s")
_FRAME_MARK = b"ITEM: TIMESTEP\n"
_PLAN = ".plan.json"
_CHUNK_MARK = re.compile(r"^#\s*lmpgran:\s*chunked-run\s+(\d+)\s*$")
_CHECKPOINT_MARK = re.compile(r"^#\s*lmpgran:\s*checkpoint\s+(\d+)\s*$")
_RUN_LINE = re.compile(r"^run\s+(\d+)\s*$")

@dataclass(frozen=True)
class Piece:
    """A slice of a rendered input: commands, one long run to execute in chunks, or a checkpoint.

    Attributes
    ----------
    commands : str
        LAMMPS commands to execute as they are ('' for a run piece).
    run_steps : int
        Steps of the long run (0 for a commands piece).
    chunk_steps : int
        Steps per chunk of that run.
    checkpoint_step : int
        For a checkpoint piece (its commands write the restart file): the vibration
        step of the checkpoint; else 0.
    """

    commands: str = ""
    run_steps: int = 0
    chunk_steps: int = 0
    checkpoint_step: int = 0


def split_input(text):
    """Split a rendered input at its ``chunked-run`` and ``checkpoint`` marks.

    Returns
    -------
    list of Piece
    """
    pieces, pending, chunk, checkpoint = [], [], None, None
    for line in text.splitlines():
        stripped = line.strip()
        if mark := _CHUNK_MARK.match(stripped):
            chunk = int(mark.group(1))
            continue
        if mark := _CHECKPOINT_MARK.match(stripped):
            pieces.append(Piece(commands="\n".join(pending)))
            pending, checkpoint = [], int(mark.group(1))
            continue
        run_line = _RUN_LINE.match(stripped)
        if chunk is not None and run_line:
            pieces.append(Piece(commands="\n".join(pending)))
            pieces.append(Piece(run_steps=int(run_line.group(1)), chunk_steps=chunk))
            pending, chunk = [], None
            continue
        if checkpoint is not None and stripped.startswith("write_restart"):
            pieces.append(Piece(commands=stripped, checkpoint_step=checkpoint))
            checkpoint = None
            continue
        pending.append(line)
    pieces.append(Piece(commands="\n".join(pending)))
    return [p for p in pieces if p.run_steps or p.commands.strip()]


def _now():
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _execute(lmp, pieces, on_chunk, on_checkpoint):
    """Execute pieces in order; stop early when ``on_checkpoint(step)`` returns True."""
    for piece in pieces:
        if piece.run_steps:
            done = 0
            while done < piece.run_steps:
                n = min(piece.chunk_steps, piece.run_steps - done)
                lmp.command(f"run {n} post no" if done == 0 else f"run {n} pre no post no")
                done += n
                on_chunk(n)
        else:
            lmp.commands_string(piece.commands)
            if piece.checkpoint_step and on_checkpoint(piece.checkpoint_step):
                return


def _offset_before_row(path, step):
    """Byte offset of the last line of a ``fix ave/time`` file if that row is for ``step``, else the size.

    A resumed ``fix ave/time`` writes the row of the step it is defined on again, so the
    file is cut back to before it.
    """
    size = path.stat().st_size
    with open(path, "rb") as handle:
        handle.seek(max(0, size - 4096))
        tail = handle.read()
    stripped = tail.rstrip(b"\n")
    last = stripped.rsplit(b"\n", 1)[-1]
    if last.split()[:1] == [str(step).encode()]:
        return size - (len(tail) - len(stripped)) - len(last)
    return size


def _offset_of_frames_from(path, step):
    """Byte offset of the first dump frame with timestep ≥ ``step`` (the size if there is none).

    Searches back from the end, so it costs the frames after ``step``, not the file.
    """
    size = path.stat().st_size
    if size == 0:
        return 0
    with open(path, "rb") as handle, mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as data:
        offset, end = size, size
        while (found := data.rfind(_FRAME_MARK, 0, end)) >= 0:
            line_end = data.find(b"\n", found + len(_FRAME_MARK))
            text = data[found + len(_FRAME_MARK):line_end if line_end >= 0 else size].strip()
            if text.isdigit() and int(text) < step:
                break
            offset, end = found, found
    return offset


def _count_frames(path, chunk_bytes=8 << 20):
    """Frames in a text dump (``ITEM: TIMESTEP`` lines), read in chunks: memory does not grow with the file."""
    found, carry = 0, b""
    with open(path, "rb") as handle:
        while block := handle.read(chunk_bytes):
            data = carry + block
            found += data.count(_FRAME_MARK)
            carry = data[-(len(_FRAME_MARK) - 1):]  # a mark cut by the chunk edge is counted in the next
    return found


def outputs(sp):
    """Output files a run of this engine appends to while vibrating."""
    return LIGGGHTS_OUTPUTS if sp.engine == "liggghts" else OUTPUTS


def _output_offsets(run_dir, step, sp):
    """Sizes (bytes) to cut each existing output file back to when resuming at ``step``.

    LAMMPS's outputs are complete up to the checkpoint when it is recorded (the runner
    is in the same process); LIGGGHTS writes on while the runner reads its screen, so
    its dumps are cut before the checkpoint's frame, which the resumed run writes again.
    """
    offsets = {}
    liggghts = sp.engine == "liggghts"
    for name in outputs(sp):
        path = run_dir / name
        if not path.exists():
            continue
        if liggghts:
            offsets[name] = _offset_of_frames_from(path, step)
        else:
            offsets[name] = _offset_before_row(path, step) if name == "com.txt" else path.stat().st_size
    return offsets


def _usable_checkpoint(run_dir, sp, dump_every, checkpoint_every):
    """The checkpoint record to resume from, or None (no checkpoint, or one of another setup)."""
    record = RunFolder(run_dir).read_checkpoint()
    if not record:
        return None
    same = (record.get("run_id") == sp.run_id
            and record.get("template_sha256") == render.template_hash(render.template_name(sp))
            and record.get("dump_every") == dump_every and record.get("checkpoint_every") == checkpoint_every)
    if not same:
        return None
    for name, size in record["offsets"].items():
        path = run_dir / name
        if not path.exists() or path.stat().st_size < size:
            return None
    return record


def _cut_outputs_back(run_dir, record, sp):
    """Truncate output files to a checkpoint's offsets; remove those it did not have yet."""
    for name in outputs(sp):
        path = run_dir / name
        if name in record["offsets"]:
            os.truncate(path, record["offsets"][name])
        else:
            path.unlink(missing_ok=True)


@dataclass(frozen=True)
class _Plan:
    """What an attempt executes: the input and where it starts (shared with other MPI ranks)."""

    text: str
    resume_step: int

    def to_json(self):
        return json.dumps({"text": self.text, "resume_step": self.resume_step})

    @classmethod
    def from_json(cls, text):
        return cls(**json.loads(text))


def _render(sp, dump_every, checkpoint_every, resume_step=None):
    return render.render(rendered_length(sp), dump_every=dump_every, checkpoint_every=checkpoint_every,
                         resume_step=resume_step, checkpoint_at_end=sp.converges)


def _prepare(sp, run_dir, dump_every, checkpoint_every, resume):
    """Rank 0: decide fresh start or resume, set files up, return the plan."""
    record = _usable_checkpoint(run_dir, sp, dump_every, checkpoint_every) if resume else None
    input_name, resume_name, log_name = FILES[sp.engine]
    if sp.engine == "liggghts":
        runfolder.write_atomic(run_dir / "floor.stl", render.floor_mesh(sp))
    if record is None:
        RunFolder(run_dir).clear_checkpoints()
        text = _render(sp, dump_every, checkpoint_every)
        runfolder.write_atomic(run_dir / input_name, text)
        for name in (*outputs(sp), "relax.txt", log_name, SCREEN):
            (run_dir / name).unlink(missing_ok=True)
        return _Plan(text, 0)
    _cut_outputs_back(run_dir, record, sp)
    text = _render(sp, dump_every, checkpoint_every, resume_step=record["step"])
    runfolder.write_atomic(run_dir / resume_name, text)
    return _Plan(text, record["step"])


def _new_manifest(sp, run_dir, previous, plan, dump_every, checkpoint_every):
    attempts = list(previous.get("attempts", [])) if previous and previous.get("run_id") == sp.run_id else []
    attempts.append({"started": _now(), "host": platform.node(), "pid": os.getpid(),
                     "resumed_from_step": plan.resume_step})
    return {
        "status": runfolder.RUNNING,
        "run_id": sp.run_id,
        "statepoint": sp.to_dict(),
        "lmpgran_version": __version__,
        "engine": sp.engine,
        "template": {"name": render.template_name(sp), "sha256": render.template_hash(render.template_name(sp))},
        "host": platform.node(),
        "pid": os.getpid(),
        "started": attempts[0]["started"],
        "dump_every": dump_every,
        "checkpoint_every": checkpoint_every,
        "attempts": attempts,
    }


def run(sp: StatePoint, run_dir, dump_every=None, progress=True, label=None, checkpoint_every=CHECKPOINT_EVERY,
        resume=True, reuse=False, wait=False, position=None):
    """Run one StatePoint in-process and leave a finished (or failed) run folder.

    Parameters
    ----------
    sp : StatePoint
    run_dir : str or Path
        Folder of this run (created if needed).
    dump_every : int or None
        Also write a dump every so many steps of the vibration.
    progress : bool
        Show a progress bar over vibration cycles.
    label : str or None
        Text in front of the progress bar (default: Γ and the waveform).
    checkpoint_every : int or None
        Write a restart file every so many blocks of vibration (None: never).
    resume : bool
        Continue from the folder's checkpoint when it has one of this run (same
        StatePoint, template, ``dump_every`` and ``checkpoint_every``); else start anew.
    reuse : bool
        If the folder already holds this run finished, return its manifest (with
        ``"reused": True``) instead of running it again.
    wait : bool
        Wait for another process's lock on the folder instead of raising.
    position : int or None
        Line of the progress bar (for several bars at once).

    Returns
    -------
    dict
        The final manifest.

    Raises
    ------
    lmpgran.run.runfolder.RunLockedError
        Another process is running this folder.
    EngineRunError
        LAMMPS stopped with an error (RelaxationError if the bed never came to rest);
        the manifest then says ``failed``.
    """
    run_dir = Path(run_dir).resolve()
    if sp.converges:
        if lammps_env.under_launcher():
            raise ParameterError("target_error", sp.target_error,
                                 "runs that stop when converged run on one process, not under mpiexec")
        checkpoint_every = 1  # it may stop, or be extended, after any block
    if sp.engine == "liggghts":
        liggghts_env.executable()  # a missing command is an error before the folder is touched
        rank = 0
    else:
        rank = lammps_env.launcher_rank()
    if rank != 0:
        return _run_follower(sp, run_dir)
    with RunFolder(run_dir).lock(wait=wait):
        previous = RunFolder(run_dir).read_manifest()
        if reuse and RunFolder(run_dir).is_finished(sp.run_id) and satisfies(previous, sp):
            return {**previous, "reused": True}
        runfolder.write_atomic(run_dir / "statepoint.json", sp.canonical_json() + "\n")
        plan = _prepare(sp, run_dir, dump_every, checkpoint_every, resume)
        runfolder.write_atomic(run_dir / _PLAN, plan.to_json())
        manifest = _new_manifest(sp, run_dir, previous, plan, dump_every, checkpoint_every)
        RunFolder(run_dir).write_manifest(manifest)
        execute = _run_liggghts if sp.engine == "liggghts" else _run_plan
        try:
            execute(sp, run_dir, plan, manifest, dump_every, checkpoint_every, progress, label, position)
        except EngineRunError as failure:
            _close_attempt(manifest, runfolder.FAILED, error=str(failure))
            RunFolder(run_dir).write_manifest(manifest)
            raise
        _close_attempt(manifest, runfolder.FINISHED)
        _finish_manifest(sp, run_dir, manifest)
        RunFolder(run_dir).write_manifest(manifest)
        if not sp.converges:  # a run that converges keeps its last restart file: it may be extended later
            RunFolder(run_dir).clear_checkpoints()
        (run_dir / _PLAN).unlink(missing_ok=True)
    return manifest


def _close_attempt(manifest, status, error=None):
    manifest["status"] = status
    manifest["finished"] = _now()
    manifest["attempts"][-1].update(ended=manifest["finished"], status=status)
    if error:
        manifest["error"] = error
        manifest["attempts"][-1]["error"] = error
    else:
        manifest.pop("error", None)


def _run_follower(sp, run_dir):
    """MPI rank > 0: run the plan rank 0 wrote, writing nothing."""
    with lammps_env.open_lammps() as lmp:
        # opening LAMMPS is collective, so it returns only once rank 0 has opened its instance,
        # which it does after writing the plan (and creating the folder): touch nothing before
        plan = _Plan.from_json((run_dir / _PLAN).read_text())
        try:
            with contextlib.chdir(run_dir):
                _execute(lmp, split_input(plan.text), lambda n: None, lambda step: None)
        except Exception as err:  # noqa: BLE001 - LAMMPS raises plain Exception with its ERROR text
            raise EngineRunError(str(err)) from None


def _record_checkpoint(sp, run_dir, step, dump_every, checkpoint_every):
    """Write checkpoint.json for the restart file of vibration step ``step``."""
    RunFolder(run_dir).write_checkpoint({
        "run_id": sp.run_id,
        "step": step,
        "cycles": step / sp.steps_per_cycle,
        "restart": f"restart.{step}.bin",
        "offsets": _output_offsets(run_dir, step, sp),
        "template_sha256": render.template_hash(render.template_name(sp)),
        "dump_every": dump_every,
        "checkpoint_every": checkpoint_every,
        "written": _now(),
    })


def _progress_bar(sp, plan, progress, label, position):
    steps_total = (sp.transient_blocks + sp.n_blocks) * sp.block_steps
    return tqdm(total=round(steps_total / sp.steps_per_cycle), initial=round(plan.resume_step / sp.steps_per_cycle),
                unit="cycle", desc=label or f"Γ={sp.gamma:g} {sp.waveform}", disable=not progress, leave=False,
                position=position)


def _run_plan(sp, run_dir, plan, manifest, dump_every, checkpoint_every, progress, label, position):
    """Rank 0: execute the plan in LAMMPS, recording checkpoints; raises EngineRunError."""
    bar = _progress_bar(sp, plan, progress, label, position)
    steps_done = [plan.resume_step]

    def on_chunk(n_steps):
        steps_done[0] += n_steps
        bar.n = round(steps_done[0] / sp.steps_per_cycle)
        bar.refresh()

    base_steps = (sp.transient_blocks + sp.n_blocks) * sp.block_steps

    def on_checkpoint(step):
        _record_checkpoint(sp, run_dir, step, dump_every, checkpoint_every)
        if not sp.converges or step < base_steps:
            return False
        return _converged_at(sp, run_dir, manifest, step)

    log_path = run_dir / "log.lammps"
    t_start = time.perf_counter()
    try:
        with contextlib.chdir(run_dir), lammps_env.open_lammps(log_path=None if plan.resume_step else log_path) as lmp:
            if plan.resume_step:  # a resumed attempt continues the run's log
                lmp.command("log log.lammps append")
            manifest["lammps"] = lammps_env.instance_info(lmp)
            RunFolder(run_dir).write_manifest(manifest)
            _execute(lmp, split_input(plan.text), on_chunk, on_checkpoint)
    except lammps_env.EngineUnavailableError:
        raise
    except Exception as err:  # noqa: BLE001 - LAMMPS raises plain Exception with its ERROR text
        message = str(err)
        kind = RelaxationError if "relax_cap" in message else EngineRunError
        raise kind(message, log_path) from None
    finally:
        bar.close()
    wall = time.perf_counter() - t_start
    manifest["attempts"][-1]["wall_s"] = wall
    blocks = lammps_output.read_ave_chunk(run_dir / "layers_mean.txt")
    expected = sampling_blocks(sp, manifest)
    if len(blocks.steps) != expected or len(set(blocks.steps.tolist())) != expected:
        raise EngineRunError(f"expected {expected} blocks in layers_mean.txt, found {len(blocks.steps)}", log_path)


def _converged_at(sp, run_dir, manifest, step):
    """Record the T_f error after the block ending at vibration ``step``; whether the run may stop there."""
    from lmpgran.analysis import convergence  # the stopping rule is the analysis's; imported only by runs that converge

    now = convergence.progress(run_dir)
    cycles_run = step / sp.steps_per_cycle
    longest = rendered_length(sp)
    at_cap = step >= (longest.transient_blocks + longest.n_blocks) * sp.block_steps
    manifest["convergence"] = {"target_error": sp.target_error, "max_cycles": sp.max_cycles,
                               "cycles_run": round(cycles_run, 6), "steps": step,
                               "converged": now.reached(sp.target_error), **now.to_dict()}
    RunFolder(run_dir).write_manifest(manifest)
    return now.reached(sp.target_error) or at_cap


def _liggghts_failure(rc, errors, finished, tail):
    """The message of a failed LIGGGHTS run, or None if it succeeded."""
    if errors:
        return "; ".join(dict.fromkeys(errors))
    if rc != 0:
        return f"LIGGGHTS exited with code {rc}; its last lines: " + " | ".join(tail)
    if not finished:
        return "LIGGGHTS stopped before the end of the input; its last lines: " + " | ".join(tail)
    return None


def _run_liggghts(sp, run_dir, plan, manifest, dump_every, checkpoint_every, progress, label, position):
    """Run the plan with the ``liggghts`` command, following its screen; raises EngineRunError.

    The screen output is copied to ``screen.liggghts`` line by line (LIGGGHTS's own log
    loses its last lines when it aborts); its ``ERROR`` lines become the exception's
    message, and its ``lmpgran: checkpoint STEP`` lines are recorded as checkpoints.
    """
    input_name, resume_name, log_name = FILES["liggghts"]
    bar = _progress_bar(sp, plan, progress, label, position)
    screen_path = run_dir / SCREEN
    errors, tail, finished, vibrating = [], [], False, False
    t_start = time.perf_counter()
    with open(screen_path, "a" if plan.resume_step else "w") as screen:
        process = liggghts_env.start(resume_name if plan.resume_step else input_name, run_dir,
                                     None if plan.resume_step else log_name)
        try:
            for line in process.stdout:
                screen.write(line)
                text = line.strip()
                tail = [*tail[-4:], text] if text else tail
                if "liggghts" not in manifest and (version := liggghts_env.version_from_banner(text)):
                    manifest["liggghts"] = {"version": version, "executable": liggghts_env.executable()}
                    RunFolder(run_dir).write_manifest(manifest)
                if text.startswith(("ERROR", "lmpgran: ERROR")):
                    errors.append(text)
                elif text.startswith("lmpgran: vibration"):
                    vibrating = True
                elif mark := _LIGGGHTS_CHECKPOINT.match(text):
                    _record_checkpoint(sp, run_dir, int(mark.group(1)), dump_every, checkpoint_every)
                elif text == "lmpgran: finished":
                    finished = True
                elif vibrating and (thermo := _LIGGGHTS_THERMO.match(line)):
                    bar.n = round(int(thermo.group(1)) / sp.steps_per_cycle)
                    bar.refresh()
            rc = process.wait()
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
            bar.close()
    manifest["attempts"][-1]["wall_s"] = time.perf_counter() - t_start
    if (message := _liggghts_failure(rc, errors, finished, tail)) is not None:
        kind = RelaxationError if "bed not still" in message else EngineRunError
        raise kind(message, screen_path, engine="LIGGGHTS")
    expected = sp.n_blocks * sp.block_steps // sp.sample_every + 1
    found = _count_frames(run_dir / "samples.liggghts")
    if found != expected:
        raise EngineRunError(f"expected {expected} frames in samples.liggghts, found {found}", screen_path,
                             engine="LIGGGHTS")


def _finish_manifest(sp, run_dir, manifest):
    relax = lammps_output.read_key_values(run_dir / "relax.txt")
    manifest["timings"] = {"wall_s": sum(a.get("wall_s", 0.0) for a in manifest["attempts"])}
    manifest.update(
        relaxation={
            "steps": int(relax["relax_steps"]),
            "time_s": relax["relax_steps"] * sp.timestep,
            "com_rest_cm": relax["com_rest"],
            "ke_ratio": relax["ke_ratio"],
        },
        vibration={
            "steps": (sp.transient_blocks + sampling_blocks(sp, manifest)) * sp.block_steps,
            "cycles": (sp.transient_blocks + sampling_blocks(sp, manifest)) * sp.block_steps / sp.steps_per_cycle,
            "blocks": sampling_blocks(sp, manifest),
            "block_steps": sp.block_steps,
        },
        outputs=sorted(p.name for p in run_dir.iterdir() if not p.name.startswith(".") and p.is_file()),
    )
