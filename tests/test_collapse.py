"""The collapse (lmpgran.paper.collapse): one curve through sweeps drawn from it has χ²ν ≈ 1 and its local slopes;
sweeps from two different curves do not collapse."""

import numpy as np
import pandas as pd
import pytest

from lmpgran.paper import collapse
from lmpgran.paper.report import collapse_markdown
from lmpgran.plot.collapse import collapse_figure


def curve_a(x):
    """ln F = 0.3 + 0.7 u − 0.08 u² (u = ln A/D): local slope 0.7 − 0.16 u."""
    u = np.log(x)
    return np.exp(0.3 + 0.7 * u - 0.08 * u**2)


def curve_b(x):
    return 1.6 * curve_a(x) * x**0.3


def sweep(rng, swept, values, curve, relative=0.02, replicas=2):
    """A per-point table of a Γ = 2 sweep over ``swept`` with T_f/D = curve(A/D), Gaussian errors of ``relative``."""
    f, g, d, gamma = (np.full(len(values), v, dtype=float) for v in (20.0, 981.0, 0.2, 2.0))
    column = {"f [Hz]": f, "g [cm/s2]": g, "D [cm]": d, "Gamma": gamma}[swept]
    column[:] = values
    a_over_d = gamma * g / (2 * np.pi * f) ** 2 / d
    truth = curve(a_over_d) * d
    t_f = truth * (1 + relative * rng.standard_normal(len(values)))
    return pd.DataFrame({"Gamma": gamma, "f [Hz]": f, "g [cm/s2]": g, "D [cm]": d, "A/D": a_over_d,
                         "R": 10 / (gamma * a_over_d), "T_f [cm]": t_f, "T_f err [cm]": relative * truth,
                         "T_f err within [cm]": relative * truth, "replicas": replicas})


def tables(rng, second=curve_a):
    return {"paper_frequency": sweep(rng, "f [Hz]", np.linspace(5, 35, 12), curve_a),
            "paper_gravity": sweep(rng, "g [cm/s2]", np.linspace(150, 1200, 12), curve_a),
            "paper_diameter": sweep(rng, "D [cm]", np.geomspace(0.025, 1.6, 12), second)}


def test_sweeps_of_one_curve_collapse_with_chi2_near_one_and_their_local_slopes():
    rng = np.random.default_rng(1)
    chi2, dof, pulls = 0.0, 0, []
    for _ in range(40):
        sets = collapse.collapse_sets(tables(rng))
        fit = collapse.fit_curve(list(sets.values()), degree=3)
        chi2, dof = chi2 + fit.chi2, dof + fit.dof
        for s in collapse.local_slopes(list(sets.values()), fit):
            lo, hi = np.log(s.window)
            true_slope = 0.7 - 0.08 * (lo + hi)  # the mean of 0.7 − 0.16 u over [lo, hi]
            pulls.append((s.slope - true_slope) / s.slope_error)
            a, b = collapse.EXPONENT_MAP[s.swept]
            assert s.exponent == pytest.approx(a * s.slope + b)
    assert dof == 40 * (36 - 4)
    assert chi2 / dof == pytest.approx(1.0, abs=0.1)
    pulls = np.array(pulls)
    assert abs(pulls.mean()) < 0.3 and 0.7 < pulls.std() < 1.3


def test_sweeps_of_two_curves_do_not_collapse():
    rng = np.random.default_rng(2)
    groups = {g.name: g for g in collapse.fit_groups(collapse.collapse_sets(tables(rng, second=curve_b)))}
    assert groups["f, g, D"].fit.chi2_reduced > 20
    assert groups["f, g"].fit.chi2_reduced < 2  # the two sweeps of one curve still collapse
    assert groups["f, g, D"].own_chi2_reduced < 2  # each sweep alone is a smooth curve


def test_the_errors_are_chosen_in_one_place_and_say_what_they_are():
    t = sweep(np.random.default_rng(3), "g [cm/s2]", np.linspace(150, 1200, 5), curve_a)
    errors, kind = collapse.point_errors(t)
    assert kind == "between replicas, K = 2" and np.array_equal(errors, t["T_f err [cm]"].to_numpy())
    assert collapse.point_errors(t.assign(replicas=1))[1] == "within one run"
    assert collapse.collapse_set("paper_gravity", t, "g", "g [cm/s2]").error_kind == kind


def test_the_report_section_and_figure_of_the_collapse():
    sets = tables(np.random.default_rng(4))
    text = collapse_markdown(sets)
    assert "| f, g, D | 36 | 32 |" in text and "between replicas, K = 2" in text
    assert "| D sweep | 0.0777 – 4.97 |" in text
    fig = collapse.collapse_figure_of(sets)
    assert len(fig.axes) == 3 and fig.axes[0].get_xlabel() == "A/D"
    assert collapse_markdown({}).strip() == "" and collapse.collapse_figure_of({}) is None
    assert collapse_figure([], None).axes[0].get_xscale() == "log"


def test_the_committed_collapse_section_is_generated_from_the_committed_csvs():
    from pathlib import Path

    docs = Path(__file__).resolve().parent.parent / "docs"
    for folder, suffix in (("report_full", ""), ("report_quick", "_quick")):
        shown = (docs / folder / "collapse.md").read_text(encoding="utf-8")
        assert shown == collapse_markdown(collapse.read_report_tables(docs / folder, suffix))


def test_the_collapse_table_of_docs_paper_md_is_the_full_reports():
    import re
    from pathlib import Path

    docs = Path(__file__).resolve().parent.parent / "docs"
    shown = re.search(r"<!-- COLLAPSE -->\n(.*)\n<!-- /COLLAPSE -->", (docs / "paper.md").read_text(encoding="utf-8"),
                      flags=re.DOTALL)
    section = collapse_markdown(collapse.read_report_tables(docs / "report_full")).strip()
    assert shown and shown.group(1) == section.split("\n", 1)[1].strip()
