"""The study: Quinn & Hong's sweeps by preset name, the values the paper reports, and the sweeps beyond it.

Every preset named here ships as ``runs/<name>.toml`` and ``runs/<name>_quick.toml``
(:mod:`lmpgran.presets`).
"""

from __future__ import annotations

from lmpgran.io.runfolder import SweepFolder

#: Contact damping γ_n (s⁻¹) of every paper sweep (``damping`` in runs/paper_*.toml) and of the
#: single-ball jumps that feed their eq. 1b: one contact for all five beds, as in the paper.
PAPER_DAMPING = 500.0

#: Fig. 1's sweep: N = 100, Ω = 4, sine floor at Γ = 2 and 20.
FIG1 = "paper_fig1"
#: Fig. 2 is the profiles figure of this Γ sweep.
FIG2 = "paper_sine_n100_w4"
#: The paper's Γ sweeps: preset stem → label.
GAMMA_SETS = {
    "paper_sine_n100_w4": "sine, N = 100, Ω = 4",
    "paper_sine_n200_w4": "sine, N = 200, Ω = 4",
    "paper_sine_n200_w8": "sine, N = 200, Ω = 8",
    "paper_triangle_n100_w4": "triangle, N = 100, Ω = 4",
    "paper_triangle_n200_w4": "triangle, N = 200, Ω = 4",
}
#: Scaling sweeps: preset stem → (swept column, |exponent| the paper measured, exponent of T_f by eq. 1a, label).
#: The paper quotes magnitudes (its signs for g and D disagree with its own eq. 1a, T_f ∝ ω⁻¹ g^½ D^½).
SCALING_SETS = {
    "paper_frequency": ("f [Hz]", 1.167, -1.0, "frequency f (Hz)"),
    "paper_gravity": ("g [cm/s2]", 0.48, 0.5, "gravity g (cm/s²)"),
    "paper_diameter": ("D [cm]", 0.528, 0.5, "diameter D (cm)"),
}
#: The slope C = Δz/T_f² (1/cm) the paper measured, per floor waveform.
PAPER_C = {"sine": 3.0, "triangle": 5.6}

#: Beyond the paper: T_f and C against the contact stiffness K, for several masses.
BEYOND_STIFFNESS = "beyond_stiffness"
#: Beyond the paper: the same stiffness sweep with γ_n chosen per (K, m) to keep e = 0.863, the paper contact's.
BEYOND_STIFFNESS_E = "beyond_stiffness_restitution"
#: The two stiffness sweeps and how each holds the dissipation.
STIFFNESS_SETS = {BEYOND_STIFFNESS: "at fixed damping γ_n", BEYOND_STIFFNESS_E: "at fixed restitution e = 0.863"}
#: Beyond the paper: T_f against the contact damping γ_n, for two bed depths.
BEYOND_DAMPING = "beyond_damping"

#: Beyond the paper: a 3D bed (N = 400 spheres on 4 × 4 sites, μ0 = 25), sine floor, Γ = 1.5 … 4.
BEYOND_3D = "beyond_3d_n400_w4"
#: The sweeps whose kinetic temperature and velocity distributions the report compares: stem → label.
KINETIC_SETS = {FIG2: "2D, N = 100, Ω = 4", BEYOND_3D: "3D, N = 400, Ω = 4 × 4"}

#: The paper's sweeps, run first, then the single-ball jumps, then the sweeps beyond the paper.
PAPER_PRESETS = [FIG1, *GAMMA_SETS, *SCALING_SETS]
BEYOND_PRESETS = [*STIFFNESS_SETS, BEYOND_DAMPING, BEYOND_3D]
PRESETS = PAPER_PRESETS + BEYOND_PRESETS
#: The bed itself: one run with a dump, drawn at four phases of a cycle (:data:`SNAPSHOT_FIGURE`).
SNAPSHOT = "bed_snapshot"
#: The snapshot of the bed (drawn in its own section of the report, not among the figures at the end).
SNAPSHOT_FIGURE = "fig12_bed.png"
#: The collapse of the scaling sweeps: T_f/D against A/D, Γ and R.
COLLAPSE_FIGURE = "fig13_collapse.png"
#: The figures the report writes (PNG files in its folder), in the order it draws them.
FIGURES = ("fig1.png", "fig2.png", "fig3.png", "fig5.png", "fig6.png", "fig4.png", "fig7_stiffness.png",
           "fig8_tkin.png", "fig9_tkin_profiles.png", "fig10_velocities.png", "fig11_3d_profiles.png", SNAPSHOT_FIGURE,
           COLLAPSE_FIGURE)

#: The single-ball jumps' sweep (``paper_jump`` or ``paper_jump_quick``) and their table in it (and beside the report).
JUMP_SWEEP = "paper_jump"
JUMP_TABLE = SweepFolder.JUMP_HEIGHTS
#: The settings of the single-ball jumps that feed the report's eq. 1b, stated once: the jump sweep's base values
#: (the paper's contact) for the quick and the full report; Γ and both waveforms are the jump sweep's defaults.
JUMP_SETTINGS = {True: {"cycles": 100, "damping": PAPER_DAMPING}, False: {"cycles": 400, "damping": PAPER_DAMPING}}


def suffix(quick: bool) -> str:
    """``"_quick"`` for the quick variants of the presets, else ``""``."""
    return "_quick" if quick else ""

#: Independent runs per state point that the quick ``lmpgran report`` runs unless told otherwise: enough for every
#: interval of the report to come from the scatter between realizations (a Student t over 3 degrees of freedom).
REPORT_REPLICAS = 4


def report_replicas(quick: bool) -> int | None:
    """Replicas per state point that ``lmpgran report`` runs unless told otherwise.

    Parameters
    ----------
    quick : bool
        The quick report (the ``_quick`` presets).

    Returns
    -------
    int or None
        :data:`REPORT_REPLICAS` for the quick report; None (each full-length preset's own ``replicas``, 2, whose
        ``target_error`` is set for the mean of that many) for the full one.
    """
    return REPORT_REPLICAS if quick else None

#: The sweeps of the collapse (T_f/D against A/D): stem → (swept column, label).  The Γ sweep of the same bed
#: (N = 200, Ω = 4, sine floor, f = 20 Hz, D = 0.2 cm) moves A/D at fixed f, g and D.
COLLAPSE_SETS = {
    "paper_frequency": ("f [Hz]", "f sweep"),
    "paper_gravity": ("g [cm/s2]", "g sweep"),
    "paper_diameter": ("D [cm]", "D sweep"),
    "paper_sine_n200_w4": ("Gamma", "Γ sweep (N = 200, Ω = 4, sine)"),
}
#: The groups of sweeps whose collapse the report tests: name → stems (the first group gives the local slopes).
COLLAPSE_GROUPS = {
    "f, g, D": ("paper_frequency", "paper_gravity", "paper_diameter"),
    "f, g": ("paper_frequency", "paper_gravity"),
    "f, D": ("paper_frequency", "paper_diameter"),
    "g, D": ("paper_gravity", "paper_diameter"),
    "f, g, Γ": ("paper_frequency", "paper_gravity", "paper_sine_n200_w4"),
    "f, g, D, Γ": ("paper_frequency", "paper_gravity", "paper_diameter", "paper_sine_n200_w4"),
}
