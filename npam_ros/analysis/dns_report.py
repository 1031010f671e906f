"""The thesis's tables reproduced on our own Navier–Stokes reference data.

For every case with a reference force history (``npam_ros/data/reference``,
docs/cfd.md) this module

1. takes one period: the phase average of the last (up to) five whole
   periods — the thesis used one period of its periodic cases and averaged
   five of its non-periodic ones (section 3.2.1); averaging five everywhere
   is the same for a periodic flow and the thesis's choice otherwise;
2. fits the chapter-3 constants with :func:`npam_ros.analysis.fitting.fit_all`
   (tables 3.3, 3.5, 3.11, 3.12);
3. runs NPAM Option 1 (mean forces of that period in) and Option 2 with the
   fitted constants, both E models, and measures ε_avg, ε_max, σ of Ct and
   Cz against it (tables 4.1–4.8);

and writes a Markdown report with the thesis's values beside ours, relative
differences, the period-to-period change of the means, and figures like the
thesis's 3.4/3.5 and 4.1–4.8.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from importlib import resources
import json
import math
import os
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from npam_ros.analysis.fitting import fit_all, FitResult
from npam_ros.analysis.plotting import plot_ct_cz, plot_forces_periods
from npam_ros.analysis.statistics import compare_coefficients, ErrorStats
from npam_ros.io.force_history import (ForceHistory, phase_average, read_force_history,
                                       whole_periods)
from npam_ros.models.cases import CASE_NAMES, thesis_case
from npam_ros.models.coefficients import Coefficients
from npam_ros.models.npam import ConvergenceError, predict

MODELS = ((1, 'constant', '4.1', '4.2'), (1, 'parabolic', '4.3', '4.4'),
          (2, 'constant', '4.5', '4.6'), (2, 'parabolic', '4.7', '4.8'))
CONSTANTS = (('k1', 'k1_alpha2', '3.3'), ('k2', 'k2_alpha2', '3.3'),
             ('cl_pos', 'cl_pos', '3.5'), ('cl_neg', 'cl_neg', '3.5'),
             ('cd_pos', 'cd_cut_pos', '3.11'), ('cd_neg', 'cd_cut_neg', '3.11'),
             ('e_pos', 'e_pos', '3.12'), ('e_neg', 'e_neg', '3.12'))


def thesis_statistics() -> Dict[Tuple[str, str], ErrorStats]:
    """The thesis's error tables as ``{(table, case): ErrorStats}`` (tables 3.2–4.8)."""
    text = resources.files('npam_ros').joinpath('data/thesis_statistics.csv').read_text()
    rows = csv.DictReader(line for line in text.splitlines() if not line.startswith('#'))
    return {(r['table'], r['case']): ErrorStats(float(r['eps_avg']), float(r['eps_max']),
                                                float(r['sigma']), 0) for r in rows}


@dataclass
class CaseAnalysis:
    """Everything the report says about one case."""

    name: str
    periods_averaged: int
    period_means: np.ndarray            # (n_periods, 2): mean F̂x, F̂z of every whole period
    one_period: ForceHistory
    fit: FitResult
    models: Dict[Tuple[int, str], dict] = field(default_factory=dict)
    provenance: Dict[str, object] = field(default_factory=dict)
    per_period: List[FitResult] = field(default_factory=list)  # one fit per averaged period

    def scatter(self, attr: str) -> float:
        """Standard deviation of constant ``attr`` over the single-period fits (nan if < 2)."""
        v = [getattr(f, attr) for f in self.per_period]
        return float(np.std(v)) if len(v) >= 2 else float('nan')

    @property
    def periodicity(self) -> Tuple[float, float]:
        """Change of the mean F̂x, F̂z between the last two periods, relative to the force.

        Divided by ``max(|mean|, std)`` of that force over the averaged period:
        a mean near zero (θm = 0: F̄z ≈ 0 by symmetry) would make a plain
        relative change meaningless, so the force's own fluctuation sets the
        scale there.
        """
        if len(self.period_means) < 2:
            return float('nan'), float('nan')
        a, b = self.period_means[-2], self.period_means[-1]
        std = (float(np.std(self.one_period.fx_hat)), float(np.std(self.one_period.fz_hat)))
        return tuple(float(abs(b[i] - a[i]) / max(abs(b[i]), std[i], 1e-12)) for i in range(2))


def _period_means(history: ForceHistory, period: float) -> np.ndarray:
    m0, m1 = whole_periods(history, period)
    t = history.t_hat
    out = []
    for m in range(m0, m1):
        sel = (t >= m * period - 1e-9) & (t < (m + 1) * period - 1e-9)
        out.append((history.fx_hat[sel].mean(), history.fz_hat[sel].mean()))
    return np.array(out).reshape(-1, 2)


def per_period_fits(history: ForceHistory, kin, n_last: int, n_bins: int) -> List[FitResult]:
    """Chapter-3 fits of each of the last ``n_last`` whole periods on its own.

    Their spread is the period-to-period scatter of the constants: zero for
    a periodic flow, the sampling uncertainty of a five-period average
    (÷ √5) for a non-periodic one.
    """
    m0, m1 = whole_periods(history, kin.period)
    out = []
    for m in range(max(m0, m1 - int(n_last)), m1):
        keep = history.t_hat <= (m + 1) * kin.period + 1e-9
        one = phase_average(ForceHistory(history.t_hat[keep], history.fx_hat[keep],
                                         history.fz_hat[keep], metadata=history.metadata,
                                         kinematics=kin), kin.period, n_bins=n_bins,
                            n_periods=1)
        out.append(fit_all(one, kin))
    return out


def analyse_case(name: str, history: ForceHistory, n_bins: Optional[int] = None
                 ) -> CaseAnalysis:
    """Fit the constants and run the four NPAM variants on one case's reference.

    ``n_bins`` (phase grid of the average) defaults to the native number of
    samples per period, so that a uniformly sampled reference is averaged
    without interpolating across the jumps of Cl at α_eff = 0.
    """
    kin = history.kinematics or thesis_case(name).kinematics
    if n_bins is None:
        n_bins = max(50, int(round(kin.period / float(np.median(np.diff(history.t_hat))))))
    m0, m1 = whole_periods(history, kin.period)
    n = min(5, m1 - m0)
    if n < 1:
        raise ValueError(f'reference of case {name} covers {m1 - m0} whole periods: allowed '
                         f'at least 1')
    one = phase_average(history, kin.period, n_bins=n_bins, n_periods=n)
    fit = fit_all(one, kin)
    coeffs = Coefficients(fit.cl_pos, fit.cl_neg, fit.k1_alpha2, fit.k2_alpha2,
                          fit.cd_cut_pos, fit.cd_cut_neg)
    analysis = CaseAnalysis(name, n, _period_means(history, kin.period), one, fit,
                            per_period=per_period_fits(history, kin, n, n_bins))
    means = (float(np.mean(one.fx_hat)), float(np.mean(one.fz_hat)))
    ct_ref, cz_ref = one.ct, one.cz
    for option, e_model, _, _ in MODELS:
        try:
            r = predict(kin, coeffs, option, e_model, means if option == 1 else None)
        except (ConvergenceError, ValueError) as exc:
            analysis.models[(option, e_model)] = {'error': str(exc)}
            continue
        comp = compare_coefficients(r.t, r.ct, r.cz, one.t_hat, ct_ref, cz_ref, kin=kin,
                                    period=kin.period)
        analysis.models[(option, e_model)] = {'result': r, 'ct': comp.ct, 'cz': comp.cz}
    return analysis


def load_references(directory, names: Optional[Sequence[str]] = None
                    ) -> Dict[str, Tuple[ForceHistory, dict]]:
    """Reference histories ``<case>.csv`` (+ provenance ``<case>.json``) in a directory.

    ``names``: the cases to look for (default: the 18 of the grid); ``()``
    takes every ``*.csv`` of the directory (e.g. ``reference/offgrid``).
    """
    out = {}
    if names is not None and not names:
        names = sorted(p.stem for p in Path(directory).glob('*.csv'))
    for name in CASE_NAMES if names is None else names:
        csv_path = Path(directory) / f'{name}.csv'
        if not csv_path.is_file():
            continue
        meta_path = csv_path.with_suffix('.json')
        prov = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
        out[name] = (read_force_history(csv_path), prov)
    return out


def _rel(ours: float, theirs: float) -> str:
    if theirs == 0.0:
        return 'n/a'
    return f'{100.0 * (ours - theirs) / abs(theirs):+.1f} %'


def _constants_table(analyses: List[CaseAnalysis], keys) -> List[str]:
    head = '| case | ' + ' | '.join(f'{k} ours | thesis | Δ' for k, _, _ in keys) + ' |'
    lines = [head, '|' + '---|' * (1 + 3 * len(keys))]
    for a in analyses:
        extras = thesis_case(a.name).extras
        cells = []
        for key, attr, _ in keys:
            ours, theirs = getattr(a.fit, attr), extras[key]
            cells += [f'{ours:+.4f}', f'{theirs:+.4f}', _rel(ours, theirs)]
        lines.append(f'| {a.name} | ' + ' | '.join(cells) + ' |')
    return lines


Agreement = Tuple[str, int, int, float, str]


def agreement(analyses: List[CaseAnalysis], tol: float = 0.10) -> List[Agreement]:
    """Per constant: ``(name, cases within tol, cases, median |Δ|, worst case)``.

    Δ = (ours − thesis)/|thesis| (cases whose thesis value is 0 are left out).
    """
    out = []
    for key, attr, _ in CONSTANTS:
        rel = {}
        for a in analyses:
            theirs = thesis_case(a.name).extras[key]
            if theirs != 0.0:
                rel[a.name] = (getattr(a.fit, attr) - theirs) / abs(theirs)
        if not rel:
            continue
        mags = np.abs(np.array(list(rel.values())))
        worst = max(rel, key=lambda n: abs(rel[n]))
        out.append((key, int(np.sum(mags <= tol)), len(rel), float(np.median(mags)),
                    f'{worst} ({100 * rel[worst]:+.0f} %)'))
    return out


def drag_conditioning(a: CaseAnalysis) -> Tuple[float, float, float]:
    """``(corr(K1, K2), K1 + K2⟨α²⟩ ours, the same with the thesis's K1, K2)``.

    The least-squares fit of ``Cd = K1 + K2 α²`` (eq. 3.4) over samples of
    α = θ − atan(ḣ) (eq. 3.5) has the estimate correlation
    ``−⟨α²⟩/√⟨α⁴⟩`` (from ``(AᵀA)⁻¹`` with ``A = [1, α²]``): close to −1,
    so K1 and K2 trade against each other and K1, the small intercept, is
    poorly determined; their combination ``K1 + K2⟨α²⟩`` — the period-mean
    drag of the law — is what the data fix.
    """
    kin = a.one_period.kinematics
    t = kin.period_samples(2000)
    alpha = kin.pitch(t) - np.arctan(kin.plunge_rate(t))
    m2, m4 = float(np.mean(alpha ** 2)), float(np.mean(alpha ** 4))
    th = thesis_case(a.name).extras
    return (-m2 / math.sqrt(m4), a.fit.k1_alpha2 + a.fit.k2_alpha2 * m2,
            th['k1'] + th['k2'] * m2)


def _agreement_table(analyses: List[CaseAnalysis]) -> List[str]:
    lines = ['| constant (table) | cases within 10 % of the thesis | median abs. Δ | worst case |',
             '|---|---|---|---|']
    tables = {k: t for k, _, t in CONSTANTS}
    for key, n_ok, n, med, worst in agreement(analyses):
        lines.append(f'| {key} ({tables[key]}) | {n_ok} of {n} | {100 * med:.1f} % | {worst} |')
    rel = {a.name: drag_conditioning(a) for a in analyses}
    if rel:
        d = {k: (v[1] - v[2]) / abs(v[2]) for k, v in rel.items()}
        mags = np.abs(np.array(list(d.values())))
        worst = max(d, key=lambda k: abs(d[k]))
        corr = [v[0] for v in rel.values()]
        lines.append(f'| K1 + K2⟨α²⟩ (3.3, period-mean drag of the law) | '
                     f'{int(np.sum(mags <= 0.10))} of {len(d)} | {100 * np.median(mags):.1f} % | '
                     f'{worst} ({100 * d[worst]:+.0f} %) |')
        lines += ['', f'K1 and K2 are fitted together and their estimates are strongly '
                  f'anti-correlated (correlation {min(corr):.2f} to {max(corr):.2f} over these '
                  'cases, `dns_report.drag_conditioning`): K1, the small intercept, carries the '
                  'error of the split, while the period-mean drag K1 + K2⟨α²⟩ is well '
                  'determined.']
    return lines


def _scatter_table(analyses: List[CaseAnalysis]) -> List[str]:
    keys = CONSTANTS[:4]
    lines = ['| case | periods | share of α_eff < 0 | '
             + ' | '.join(f'{k} ± std (std / thesis)' for k, _, _ in keys)
             + ' |', '|' + '---|' * (3 + len(keys))]
    for a in analyses:
        extras = thesis_case(a.name).extras
        cells = []
        for key, attr, _ in keys:
            sd = a.scatter(attr)
            cells.append(f'{getattr(a.fit, attr):+.3f} ± {sd:.3f} '
                         f'({100 * sd / abs(extras[key]):.0f} %)' if extras[key] else '—')
        share = a.fit.n_neg / max(a.fit.n_samples, 1)
        lines.append(f'| {a.name} | {len(a.per_period)} | {100 * share:.0f} % | '
                     + ' | '.join(cells) + ' |')
    return lines


def _stats_table(analyses: List[CaseAnalysis], thesis) -> List[str]:
    lines = ['| case | model | Ct ε_avg ours | thesis | Ct ε_max ours | thesis | Ct σ ours | '
             'thesis | Cz ε_avg ours | thesis | Cz ε_max ours | thesis | Cz σ ours | thesis |',
             '|' + '---|' * 14]
    sums: Dict[Tuple[int, str], List[float]] = {}
    for a in analyses:
        for option, e_model, t_ct, t_cz in MODELS:
            m = a.models[(option, e_model)]
            label = f'Opt {option}, E {e_model}'
            if 'error' in m:
                lines.append(f'| {a.name} | {label} | ' + ' | '.join(['—'] * 12) + ' |')
                continue
            th_ct, th_cz = thesis[(t_ct, a.name)], thesis[(t_cz, a.name)]
            cells = []
            for ours, theirs in ((m['ct'], th_ct), (m['cz'], th_cz)):
                for attr in ('eps_avg', 'eps_max', 'sigma'):
                    cells += [f'{getattr(ours, attr):.4f}', f'{getattr(theirs, attr):.4f}']
            lines.append(f'| {a.name} | {label} | ' + ' | '.join(cells) + ' |')
            s = sums.setdefault((option, e_model), [])
            s.append((m['ct'].eps_avg, th_ct.eps_avg, m['cz'].eps_avg, th_cz.eps_avg))
    lines += ['', '| model | cases | mean Ct ε_avg ours | thesis (same cases) | '
              'mean Cz ε_avg ours | thesis (same cases) | median Ct ε_avg ours | thesis | '
              'median Cz ε_avg ours | thesis |', '|' + '---|' * 10]
    for (option, e_model), rows in sums.items():
        r = np.array(rows)
        med = np.median(r, axis=0)
        lines.append(f'| Opt {option}, E {e_model} | {len(rows)} | {r[:, 0].mean():.4f} | '
                     f'{r[:, 1].mean():.4f} | {r[:, 2].mean():.4f} | {r[:, 3].mean():.4f} | '
                     f'{med[0]:.4f} | {med[1]:.4f} | {med[2]:.4f} | {med[3]:.4f} |')
    return lines


def _figures(a: CaseAnalysis, img_dir: Path, rel_to: Path, history: ForceHistory) -> List[str]:
    kin = a.one_period.kinematics
    out = []
    try:
        p = plot_forces_periods(history, kin.period, img_dir / f'forces_{a.name}.png',
                                title=f'Case {a.name}: last two periods (figs. 3.4/3.5)')
        out.append(os.path.relpath(p, rel_to))
    except ValueError:
        pass
    for e_model in ('constant', 'parabolic'):
        series = {}
        for option in (1, 2):
            m = a.models[(option, e_model)]
            if 'result' in m:
                r = m['result']
                series[f'NPAM option {option}'] = (r.t, r.ct, r.cz)
        series['OpenFOAM (ours)'] = (a.one_period.t_hat, a.one_period.ct, a.one_period.cz)
        t = kin.period_samples(1000)
        p = plot_ct_cz(t, kin.period, series, h_hat=kin.plunge(t),
                       path=img_dir / f'ct_cz_{a.name}_{e_model}.png',
                       title=f'Case {a.name}: NPAM vs our DNS, E {e_model} (figs. 4.1–4.12)',
                       reference_label='OpenFOAM (ours)')
        out.append(os.path.relpath(p, rel_to))
    return out


def write_report(reference_dir, out_md, img_dir) -> List[CaseAnalysis]:
    """Analyse every available case and write the Markdown report with its figures."""
    refs = load_references(reference_dir)
    out_md, img_dir = Path(out_md), Path(img_dir)
    img_dir.mkdir(parents=True, exist_ok=True)
    analyses, figures = [], {}
    for name, (hist, prov) in refs.items():
        a = analyse_case(name, hist)
        a.provenance = prov
        analyses.append(a)
        figures[name] = _figures(a, img_dir, out_md.parent, hist)
    thesis = thesis_statistics()
    lines = ['# The thesis\'s tables on our own Navier–Stokes data',
             '',
             'Generated by `npam report` (npam_ros/analysis/dns_report.py) from the reference',
             f'force histories in `{_shown(reference_dir)}`; {len(analyses)} of 18 cases'
             ' available.',
             'Each case: phase average of its last (up to) five whole periods; constants by',
             'the library\'s chapter-3 fits; NPAM with those constants (Option 1 fed with',
             'the mean forces of that period). Thesis values from its tables; Δ = relative',
             'difference of ours from the thesis\'s.', '']
    if not analyses:
        lines.append('No reference data yet: see docs/cfd.md for the simulation queue.')
    else:
        lines += ['## Provenance and periodicity', '',
                  'ΔF̄: change of the period mean between the last two periods, over '
                  'max(|mean|, std of the force).', '',
                  '| case | mesh | cells | Δt | periods simulated | periods averaged | '
                  'ΔF̄x last period | ΔF̄z last period |', '|---|---|---|---|---|---|---|---|']
        for a in analyses:
            px, pz = a.periodicity
            p = a.provenance
            dt = p.get('dt')
            lines.append(f"| {a.name} | {p.get('mesh_level', '?')} | {p.get('mesh_cells', '?')} "
                         f"| {f'{dt:.3g}' if isinstance(dt, float) else '?'} | "
                         f"{p.get('periods', len(a.period_means))} | {a.periods_averaged} "
                         f"| {100 * px:.2f} % | {100 * pz:.2f} % |")
        lines += ['', '## Agreement with the thesis\'s constants', '']
        lines += _agreement_table(analyses)
        lines += ['', 'Period-to-period scatter: each of the averaged periods fitted on its own; '
                  'std over them (a periodic flow gives ~0; for a non-periodic one the '
                  'five-period average is uncertain by about std/√5).  The share of the '
                  'period with α_eff < 0 is how much of the data Cl− and Cd− rest on.', '']
        lines += _scatter_table(analyses)
        lines += ['', '## Tables 3.3 and 3.5: K1, K2 (Cd = K1 + K2 α²) and Cl±', '']
        lines += _constants_table(analyses, CONSTANTS[:4])
        lines += ['', '## Tables 3.11 and 3.12: Cd± (with the cut-off) and E±', '']
        lines += _constants_table(analyses, CONSTANTS[4:])
        lines += ['', '## Tables 4.1–4.8: NPAM against our data (|model − DNS| of Ct, Cz)',
                  '']
        lines += _stats_table(analyses, thesis)
        lines += ['', '## Figures', '']
        for name, figs in figures.items():
            for f in figs:
                lines.append(f'![{name}]({f})')
            lines.append('')
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_md.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return analyses


def _shown(path) -> str:
    """``path`` relative to the working directory when inside it (no machine paths in docs)."""
    try:
        return os.path.relpath(path) if not os.path.relpath(path).startswith('..') else str(path)
    except ValueError:
        return str(path)


def default_reference_dir() -> Optional[Path]:
    """The package's bundled reference directory."""
    return Path(str(resources.files('npam_ros').joinpath('data/reference')))
