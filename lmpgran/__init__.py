"""lmpgran: LAMMPS driver and post-processor for vertically vibrated granular beds.

The data flow is one-directional (see ``DESIGN.md`` in the project's shared folder)::

    theory ─► contact ─► params ─► render ─► lammps_env ─► runner ─► sweep
                                                    (files on disk)
    lammps_output ─► profiles ─► fits ─► report

Pure physics (``theory``) sits upstream of everything because the StatePoint's
validation uses the jump height of a single ball.  The readers of LAMMPS's own
output files (``lammps_output``, numpy only) are used by the runner to check a run
and by the analysis side.  The analysis side (``lammps_output``, ``profiles``,
``fits``, ``report``) never imports the runner, so post-processing
works where LAMMPS is not installed.
"""

__version__ = "0.1.0"
