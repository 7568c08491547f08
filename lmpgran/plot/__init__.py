"""Figures: functions that draw on a Matplotlib ``Axes`` (and return it) or build a ``Figure`` without pyplot.

No function here selects a backend or touches pyplot's state, so they work the same in a
script, a notebook or a cluster job; a PNG is written only at the edge, by :func:`save_figure`
(``Figure.savefig`` needs no backend switch).

``profiles``       run folders' profiles with their Fermi fits and T_f against Γ with eq. 1a
                   (``profiles.png``), a dump's profile with both fits (``profile.png``)
``paper_figures``  the paper's figures 1 and 3–6 and the stiffness figure 7 (drawn from the data
                   :mod:`lmpgran.paper` prepares)
``kinetic_figures`` T_f against T_kin, T_kin(z), the velocity distributions
``collapse``       T_f/D against A/D, Γ and R for the scaling sweeps, with their common curve
``bed``            the bed itself: particles to scale coloured by speed, the floor, the walls
                   (:func:`~lmpgran.plot.bed.snapshot_figure`, :class:`~lmpgran.plot.bed.BedMovie`)
``movie``          a :class:`~lmpgran.plot.bed.BedMovie` written with Matplotlib's animation writers
                   (``.gif``: Pillow, ``.mp4``: ffmpeg), renamed into place when complete
"""

from lmpgran.plot.profiles import (
    draw_dump_profile,
    draw_fits,
    draw_profiles,
    draw_temperatures,
    dump_profile_figure,
    eq1a_curve,
    profiles_figure,
    save_figure,
)

__all__ = [
    "draw_dump_profile",
    "draw_fits",
    "draw_profiles",
    "draw_temperatures",
    "dump_profile_figure",
    "eq1a_curve",
    "profiles_figure",
    "save_figure",
]
