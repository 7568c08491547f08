"""LAMMPS against LIGGGHTS on the same StatePoints, and which contact-law difference separates them.

Runs, side by side, for the N = 100, Ω = 4 sine bed at Γ = 2 and 3:

1. ``lammps``   — lmpgran's LAMMPS input (the paper's law: F = K δ^{3/2} − γ_n m_eff v_n,
   viscous Coulomb-capped friction, disc inertia ½ m R²);
2. ``liggghts`` — the same StatePoint with ``engine = "liggghts"`` (Hertz with a constant
   restitution, ``tangential history``, sphere inertia ⅖ m R²);
3. LAMMPS with LIGGGHTS's laws, one difference at a time: sphere inertia only; sphere inertia
   + LIGGGHTS's normal damping (``damping tsuji`` set to LIGGGHTS's prefactor √5·|β|) +
   ``tangential mindlin`` (LIGGGHTS's history spring 8 G* and γ_t/γ_n = sqrt(4 G*/Y*)); and
   the same with ``linear_nohistory`` friction instead of the spring.

and prints μ and T_f of each with their block error bars.  Usage::

    python benchmarks/compare_engines.py [--cycles 2000] [--root runs/compare_engines]

(2000 cycles: about 8 minutes on 2 cores.)  Variants 3 run the ``lmp`` executable on an input
rendered by lmpgran and edited as named; their folders hold ``in.lammps`` to check.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd
from scipy.optimize import brentq

from lmpgran import engines, report
from lmpgran.driver import sweep
from lmpgran.engines import liggghts, liggghts_params
from lmpgran.model.params import StatePoint

GAMMAS = (2.0, 3.0)


def tsuji_alpha(e):
    """LAMMPS's ``damping tsuji`` prefactor α for the restitution argument e (its polynomial)."""
    return 1.2728 - 4.2783 * e + 11.087 * e**2 - 22.348 * e**3 + 27.467 * e**4 - 18.022 * e**5 + 4.8218 * e**6


def tsuji_argument(e_liggghts):
    """The ``tsuji`` argument whose α equals LIGGGHTS's prefactor √5·|β(e)| (same η = α·sqrt(m_eff·k_n))."""
    beta = abs(math.log(e_liggghts)) / math.sqrt(math.log(e_liggghts) ** 2 + math.pi**2)
    return brentq(lambda x: tsuji_alpha(x) - math.sqrt(5.0) * beta, 1e-3, 0.999)


def liggghts_law_coeffs(sp, effective_radius, restitution, y_eff, g_eff, tangential):
    """``pair_coeff`` / ``wall/gran granular`` arguments with LIGGGHTS's laws for one contact kind."""
    k_n = sp.stiffness / math.sqrt(effective_radius)
    ratio = math.sqrt(4.0 * g_eff / y_eff)
    friction = (f"tangential mindlin {8.0 * g_eff!r} {ratio!r} {sp.friction!r}" if tangential == "mindlin"
                else f"tangential linear_nohistory {ratio!r} {sp.friction!r}")
    return f"hertz {k_n!r} {tsuji_argument(restitution)!r} damping tsuji {friction}"


def lammps_variant(sp, folder, variant):
    """Write a LAMMPS input for ``sp`` with some of LIGGGHTS's laws (see the module docstring)."""
    text = engines.render_input(sp).replace("nve/sphere disc", "nve/sphere")
    if variant != "sphere":
        nu = sp.poisson_ratio
        mapped = liggghts_params.liggghts_contact(sp.contact, sp.mass, sp.radius, nu, liggghts.restitution_matching_speed(sp))
        y1, y2 = mapped.value("youngsModulus")
        y_discs, y_walls = liggghts_params.liggghts_effective_moduli((y1, y2), nu)
        shear = 2.0 * (2.0 - nu) * (1.0 + nu)
        g_discs, g_walls = 1.0 / (2.0 * shear / y1), 1.0 / (shear / y1 + shear / y2)
        tangential = "mindlin" if variant == "liggghts_laws" else "nohistory"
        for radius, e, y, g in ((sp.radius / 2.0, mapped.restitution["particle"], y_discs, g_discs),
                                (sp.radius, mapped.restitution["wall"], y_walls, g_walls)):
            text = text.replace(sp.contact.lammps_coeffs(radius), liggghts_law_coeffs(sp, radius, e, y, g, tangential))
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "in.lammps").write_text(text)
    (folder / "statepoint.json").write_text(sp.canonical_json() + "\n")
    return folder


def run_lmp(folder):
    subprocess.run([shutil.which("lmp"), "-in", "in.lammps", "-log", "log.lammps", "-screen", "none", "-nocite"],
                   cwd=folder, check=True)
    return folder


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2000)
    parser.add_argument("--root", default="runs/compare_engines")
    args = parser.parse_args(argv)
    root = Path(args.root)
    base = {"n_particles": 100, "columns": 4, "waveform": "sine", "cycles": args.cycles,
            "transient_cycles": args.cycles // 20, "block_cycles": max(5, args.cycles // 100)}
    spec = sweep.SweepSpec("engines", base, {"engine": ["lammps", "liggghts"], "gamma": list(GAMMAS)})
    outcomes = sweep.run_sweep(spec, root, progress=True)
    rows = [("engine", o.statepoint.engine, o.statepoint.gamma, o.run_dir) for o in outcomes]
    folders = []
    for variant in ("sphere", "liggghts_laws", "liggghts_normal_viscous_friction"):
        for gamma in GAMMAS:
            sp = StatePoint(gamma=gamma, **base)
            folders.append((variant, gamma, lammps_variant(sp, root / "lammps_variants" / f"{variant}_{gamma:g}",
                                                           variant)))
    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(run_lmp, [f for *_, f in folders]))
    rows += [("lammps", variant, gamma, folder) for variant, gamma, folder in folders]
    parts = []
    for program, name, _gamma, folder in rows:
        part, _ = report.summarize([folder])  # one folder at a time: the variants share a run id
        part.insert(0, "run", f"{program}:{name}")
        parts.append(part)
    table = pd.concat(parts, ignore_index=True)
    print(table[["run", "Gamma", "T_f [cm]", "T_f err [cm]", "mu [cm]", "mu err [cm]", "chi2r Fermi"]]
          .sort_values(["Gamma", "run"]).to_string(index=False, float_format=lambda v: f"{v:.4g}"))


if __name__ == "__main__":
    main()
