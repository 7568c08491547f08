"""The section "On the paper's beds" of docs/calibration.md, generated from a committed calibration record.

    python docs/calibration_result.py    # rewrites the section between its markers

The record is ``docs/data/calibration_eq1a_quick.json``, the ``calibration.json`` that
``lmpgran calibrate --target eq1a --spec paper_sine_n200_w4_quick --bounds 400 4000 --replicas 2`` wrote.
``tests/test_docs.py`` checks that the page holds what this script makes of it.
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
RECORD = HERE / "data" / "calibration_eq1a_quick.json"
PAGE = HERE / "calibration.md"
BEGIN, END = "<!-- calibration-result: begin -->", "<!-- calibration-result: end -->"


def section(record: dict) -> str:
    """The markdown of the section (between its markers) for one calibration record."""
    lo, hi = record["interval"]
    base = record["base"]
    lines = [
        BEGIN,
        (f"`lmpgran calibrate --target eq1a --spec paper_sine_n200_w4_quick --bounds 400 4000 --replicas "
        f"{record['replicas']}` ({base['cycles']} cycles after a {base['transient_cycles']}-cycle transient, blocks of "
        f"{base['block_cycles']} cycles, Ω = {base['columns']}, {base['waveform']} floor; {len(record['evaluations'])} "
        f"values of γ_n, {len(record['runs'])} runs):"),
        "",
        (f"- best damping γ_n = {record['value']:.4g} s⁻¹, {record['level']:.0%} interval [{lo:.4g}, {hi:.4g}] "
        f"(statistical only: it does not hold the misfit below);"),
        f"- verdict: {record['verdict']}.",
        "",
        "| N | Γ | T_f [cm] (mean of K replicas ± pooled error) | eq. 1a [cm] | ratio |",
        "|---|---|---|---|---|",
    ]
    for r in record["residuals"]:
        lines.append(f"| {r['bed']['n_particles']} | {r['Gamma']:g} | {r['T_f_cm']:.4g} ± {r['T_f_err_pooled_cm']:.2g} "
                     f"(K = {r['replicas']}) | {r['target_T_f_cm']:.4g} | {r['ratio']:.3f} |")
    lines.append("")
    for bed in record["beds"]:
        lines.append(f"- N = {bed['bed']['n_particles']}: mean ln(T_f / eq. 1a) = {bed['mean_log_residual']:+.3f} "
                     f"± {bed['error']:.3f}")
    lines += ["",
              ("One damping does not make both beds follow eq. 1a: the shallow bed stays hotter than eq. 1a and the "
              "deep one colder at the best value. The depth dependence the paper does not see has to come from "
              "another part of the contact (friction, stiffness) or from the run length; this is a finding of the "
              "quick presets' length, not yet of the paper's 2000 cycles."),
              END]
    return "\n".join(lines)


def render(page: str, record: dict) -> str:
    """``page`` with its section replaced by the one ``record`` gives."""
    head, rest = page.split(BEGIN, 1)
    _old, tail = rest.split(END, 1)
    return head + section(record) + tail


if __name__ == "__main__":
    PAGE.write_text(render(PAGE.read_text(), json.loads(RECORD.read_text())))
