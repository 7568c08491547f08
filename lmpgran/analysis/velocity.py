"""Velocity distributions in height bands: scaled histograms, kurtosis and the weight of their high-velocity tails.

A run histograms every velocity component of the particles in three bands of whole layers (near the floor, at the
rest surface μ0·D, above it; :mod:`lmpgran.model.bands`) per block (:class:`~lmpgran.engines.base.BandHistograms`).
With the band's own mean ⟨v⟩ and variance ⟨δv²⟩ from the run's velocity moments (the live kinetic temperature of
the band's layers, about the band's mean), each bin centre becomes a scaled velocity c = (v − ⟨v⟩)/⟨δv²⟩^{1/2}
and the histogram a density f(c), normalised so that ∫ f dc is the fraction of the band's velocities inside the
bins (1 but for outliers beyond ±V).

What is measured, each with its jackknife error over the blocks:

* the histogram's own variance (Sheppard-corrected for the bin width w: μ₂ − w²/12), which must equal the
  band's ⟨δv²⟩ from the moments;
* the kurtosis μ₄/μ₂² (3 for a Gaussian; Sheppard-corrected μ₄ − w²μ₂/2 + 7w⁴/240);
* the tail weight P(|c| > 2) over the Gaussian's 0.0455 (1 for a Gaussian; experiments report more);
* the exponent α of f(c) ∝ exp(−b·|c|^α) fitted to the bins with |c| ≥ :data:`TAIL_FIT_FROM` (2 for a Gaussian;
  vibrated beds are reported near 3/2).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from lmpgran.engines.base import BandHistograms, BlockMoments

#: Scaled speed beyond which the tail weight is counted.
TAIL_FROM = 2.0
#: Gaussian probability of |c| > TAIL_FROM.
GAUSSIAN_TAIL = math.erfc(TAIL_FROM / math.sqrt(2.0))
#: The exponent α is fitted to bins with |c| at or above this.
TAIL_FIT_FROM = 1.0
#: The range the fitted exponent α may take (a fit that ends on a bound is reported as NaN).
ALPHA_BOUNDS = (0.2, 6.0)
#: Fewest velocities (particle-samples) a band's distribution is measured from.
MIN_VELOCITIES = 100


@dataclass(frozen=True)
class Distribution:
    """One band's distribution of one velocity component.

    Attributes
    ----------
    band : lmpgran.model.bands.Band
    component : str
    c : ndarray of float64, shape (n_bins,)
        Scaled bin centres (v − ⟨v⟩)/σ.
    pdf, pdf_error : ndarray of float64, shape (n_bins,)
        f(c) and its jackknife error.
    mean, sigma : float
        The band's ⟨v⟩ and ⟨δv²⟩^{1/2} from the moments, cm/s.
    variance_histogram, variance_histogram_error : float
        The histogram's variance (Sheppard-corrected), cm²/s².
    in_range : float
        Fraction of the band's velocities inside the bins.
    kurtosis, kurtosis_error : float
    tail_ratio, tail_ratio_error : float
        P(|c| > 2) / 0.0455.
    tail_exponent, tail_exponent_error : float
        α of exp(−b |c|^α) (NaN where too few bins are filled).
    velocities : float
        Particle-samples in the band (all blocks).
    """

    band: object
    component: str
    c: np.ndarray
    pdf: np.ndarray
    pdf_error: np.ndarray
    mean: float
    sigma: float
    variance_histogram: float
    variance_histogram_error: float
    in_range: float
    kurtosis: float
    kurtosis_error: float
    tail_ratio: float
    tail_ratio_error: float
    tail_exponent: float
    tail_exponent_error: float
    velocities: float


def _jackknife(full, loo):
    """Jackknife error from leave-one-block-out values (scalars: the blocks whose estimate failed are left out)."""
    loo = np.asarray(loo, dtype=float)
    if loo.ndim == 1:
        loo = loo[np.isfinite(loo)]
    b = len(loo)
    if b < 2 or not np.all(np.isfinite(loo)) or not np.all(np.isfinite(full)):
        return np.full_like(np.asarray(full, dtype=float), np.nan)
    return np.sqrt((b - 1) / b * np.sum((loo - loo.mean(axis=0)) ** 2, axis=0))


def _band_moments(moments: BlockMoments, band, k: int, samples: int):
    """(count, Σv, Σv²) of component k in the band's layers per block, summed over the block's samples."""
    keep = (moments.layer >= band.first) & (moments.layer <= band.last)
    return (moments.counts[:, keep].sum(axis=1) * samples, moments.first[k][:, keep].sum(axis=1) * samples,
            moments.second[k][:, keep].sum(axis=1) * samples)


def _histogram_stats(counts, centres, width):
    """Sheppard-corrected (variance, kurtosis) of a histogram."""
    n = counts.sum()
    if n <= 0:
        return np.nan, np.nan
    m = (counts * centres).sum() / n
    mu2 = (counts * (centres - m) ** 2).sum() / n
    mu4 = (counts * (centres - m) ** 4).sum() / n
    var = mu2 - width**2 / 12.0
    return var, (mu4 - 0.5 * width**2 * mu2 + 7.0 * width**4 / 240.0) / var**2


def _tail_exponent(c, counts, total, dc):
    """α of ln f = a − b |c|^α by weighted least squares over the filled bins with |c| ≥ TAIL_FIT_FROM."""
    from scipy.optimize import curve_fit

    use = (np.abs(c) >= TAIL_FIT_FROM) & (counts > 0)
    if np.count_nonzero(use) < 6:
        return np.nan
    y = np.log(counts[use] / (total * dc))

    def model(x, a, b, alpha):
        return a - b * np.abs(x) ** alpha

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            popt, _ = curve_fit(model, c[use], y, p0=(math.log(0.4), 0.5, 2.0), sigma=1.0 / np.sqrt(counts[use]),
                                bounds=((-np.inf, 1e-6, ALPHA_BOUNDS[0]), (np.inf, np.inf, ALPHA_BOUNDS[1])), maxfev=5000)
    except (RuntimeError, ValueError):
        return np.nan
    at_bound = min(popt[2] - ALPHA_BOUNDS[0], ALPHA_BOUNDS[1] - popt[2]) < 1e-3
    return np.nan if at_bound else float(popt[2])  # at a bound the law does not describe the tail


def _measure(hist, n, s1, s2, centres, width):
    """Every estimate of one band and component from block-summed arrays (hist (n_bins,), n, s1, s2 scalars).

    None with fewer than :data:`MIN_VELOCITIES` velocities or none that differ.
    """
    if n < MIN_VELOCITIES:
        return None
    mean = s1 / n
    sigma = math.sqrt(max(s2 / n - mean**2, 0.0))
    if sigma <= 0:
        return None
    c = (centres - mean) / sigma
    dc = width / sigma
    var, kurt = _histogram_stats(hist, centres, width)
    tail = (hist[np.abs(c) > TAIL_FROM].sum() + (n - hist.sum())) / n / GAUSSIAN_TAIL
    return {"mean": mean, "sigma": sigma, "c": c, "pdf": hist / (n * dc), "variance": var, "kurtosis": kurt,
            "tail": tail, "alpha": _tail_exponent(c, hist, n, dc), "in_range": hist.sum() / n}


def distributions(histograms: BandHistograms, moments: BlockMoments) -> list[Distribution]:
    """The :class:`Distribution` of every band and component of a run (bands where no particle went are left out)."""
    edges = histograms.edges
    centres, width = 0.5 * (edges[1:] + edges[:-1]), float(edges[1] - edges[0])
    out = []
    for i, band in enumerate(histograms.bands):
        for k, component in enumerate(histograms.components):
            blocks = histograms.counts[i, k]
            n_b, s1_b, s2_b = _band_moments(moments, band, moments.components.index(component),
                                             histograms.samples_per_block)
            full = _measure(blocks.sum(axis=0), n_b.sum(), s1_b.sum(), s2_b.sum(), centres, width)
            if full is None:
                continue
            loo = [_measure(blocks.sum(axis=0) - blocks[b], n_b.sum() - n_b[b], s1_b.sum() - s1_b[b],
                            s2_b.sum() - s2_b[b], centres, width) for b in range(blocks.shape[0])]
            loo = [d for d in loo if d is not None]

            def err(key, full=full, loo=loo):
                return float(_jackknife(full[key], [d[key] for d in loo]))

            pdf_err = _jackknife(full["pdf"], [np.interp(full["c"], d["c"], d["pdf"]) for d in loo])
            out.append(Distribution(band, component, full["c"], full["pdf"], pdf_err, full["mean"], full["sigma"],
                                    full["variance"], err("variance"), full["in_range"], full["kurtosis"],
                                    err("kurtosis"), full["tail"], err("tail"), full["alpha"], err("alpha"),
                                    float(n_b.sum())))
    return out


def gaussian(c):
    """The unit-variance Gaussian density at scaled velocities c."""
    return np.exp(-0.5 * np.asarray(c, dtype=float) ** 2) / math.sqrt(2.0 * math.pi)


def stretched(c, exponent: float = 1.5):
    """The unit-variance density ∝ exp(−(|c|/a)^exponent) (the experiments' exp(−c^{3/2}) for 1.5)."""
    a = math.sqrt(math.gamma(1.0 / exponent) / math.gamma(3.0 / exponent))
    norm = exponent / (2.0 * a * math.gamma(1.0 / exponent))
    return norm * np.exp(-(np.abs(np.asarray(c, dtype=float)) / a) ** exponent)
