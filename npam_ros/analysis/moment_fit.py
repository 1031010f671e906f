r"""The pitching moment, aerodynamic power and efficiency of every model against the DNS.

Every model's one-period force and moment about the pivot (``M̂ = M/(ρ U∞² c²)``,
nose up > 0, ``C_m = 2 M̂``; docs/conventions.md) is scored against our
OpenFOAM runs, phase-averaged as the force reports do
(:func:`npam_ros.analysis.extended_fit.reference_case`): ε_avg, ε_max and σ of
``|C_m,model − C_m,DNS|`` (thesis statistics), per case and as 18-case
means, then on the three runs off the grid.

* **Zero moment** — the thesis (NPAM has no moment).
* **Theodorsen** (1935), no constant (:func:`npam_ros.models.unsteady.theodorsen_garrick`).
* **NPAM + centre of pressure — ours, not the thesis's**: NPAM Option 2
  (E constant) with its constants fitted per case (thesis chapter 3) and its
  whole normal force at ``x_cp±`` per sign of α_eff, fitted per case on the
  DNS the same way (:func:`fit_npam_cop`, :func:`npam_ros.models.moment.npam_moment`);
  in-sample by construction, like NPAM's own constants.  Off the grid, the
  thesis's table and our centre of pressure of the nearest grid case.
* **Extended model**: the shipped force model, its moment with the terms
  switched in turn (:data:`EXTENDED_MOMENTS`); moment constants fitted by
  linear least squares on C_m (:func:`fit_moment_constants`), leave one
  case out (the force constants refitted in each fold, as the force's
  LOCO), or measured at rest (:func:`measured_centre_of_pressure`).
* **Vortex model** (shipped, no moment constant), its variants, and
  empirical calibrations (a gain on its moment) shown for scale.

The best model is chosen by the rule :func:`best_model` states (eligible
rows only; see :data:`ELIGIBLE`).  Power and efficiency per case:
``C̄_P = −2 ⟨F̂·ṙ_p + M̂ θ̇⟩`` and ``η = C̄t/C̄_P``
(:func:`npam_ros.core.conventions.power_coefficient`), model against DNS.

Command line::

    npam study moment --out docs/moment_results.md --img docs/img/moment
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
import os
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from npam_ros.analysis import extended_fit as xf
from npam_ros.analysis import vortex_fit as vf
from npam_ros.analysis.dns_report import analyse_case
from npam_ros.analysis.fitting import lift_drag_from_forces
from npam_ros.analysis.plotting import plt, save_figure
from npam_ros.analysis.statistics import error_stats, ErrorStats, interpolate_onto
from npam_ros.core.conventions import (moment_coefficient, power_coefficient,
                                       propulsive_efficiency, thrust_coefficient,
                                       vertical_coefficient)
from npam_ros.core.kinematics import Kinematics
from npam_ros.io.force_history import read_force_history
from npam_ros.models.cases import nearest_case
from npam_ros.models.constants import load_extended, save_extended, save_vortex, \
    save_vortex_force, save_vortex_moment
from npam_ros.models.moment import (MomentLaw, normal_force, npam_moment, NpamCop,
                                    separation_shape, write_npam_cop_table)
from npam_ros.models.npam import predict as npam_predict
from npam_ros.models.momentum import InducedVelocity
from npam_ros.models.unsteady import (added_mass_force, ExtendedModel, Motion, moment_basis,
                                      noncirculatory_moment, noncirculatory_moment_parts,
                                      pitch_added_mass_force, Terms,
                                      theodorsen_garrick, with_pitch_added_mass)
from npam_ros.models.vortex import VortexParams

GOAL_CM = 0.10
"""The goal: 18-case mean LOCO ε_avg(C_m) of the best model ≤ 0.10; off the grid ≤ 1.5 × it."""
GOAL_OFFGRID_FACTOR = 1.5
GOAL_POWER = 0.10
"""Mean relative error of the period-mean power C̄_P over the 18 cases ≤ 10 %."""
GOAL_ETA = 0.05
"""Mean |Δη| over the cases where the DNS and the model both define η ≤ 0.05."""
MOMENT_NAMES = ('g_am_moment', 'xcp0', 'xcp_sep')
VORTEX = 'vortex model, its angular-impulse moment (no moment constant)'


# ---------------------------------------------------------------------------
# One model's period and its score

@dataclass(frozen=True)
class Wrench:
    """One period of a model: ``t`` [c/U∞], force ``fx, fz`` (F̂) and moment ``m`` (M̂)."""

    t: np.ndarray
    fx: np.ndarray
    fz: np.ndarray
    m: np.ndarray
    note: str = ''


@dataclass(frozen=True)
class PowerMeans:
    """Period means: ``ct`` (C̄t), ``cp`` (C̄_P) and ``eta`` (η, NaN where undefined)."""

    ct: float
    cp: float
    eta: float


def power_means(kin: Kinematics, t, fx, fz, m) -> PowerMeans:
    """C̄t, C̄_P and η of one uniformly sampled period (sample means are period means)."""
    t = np.asarray(t, dtype=float)
    cp = power_coefficient(fx, fz, m, kin.plunge_rate(t), kin.pitch_rate(t), kin.beta)
    ct, cpm = float(np.mean(thrust_coefficient(fx))), float(np.mean(cp))
    return PowerMeans(ct, cpm, propulsive_efficiency(ct, cpm))


def dns_power(case: xf.ReferenceCase) -> PowerMeans:
    """The DNS's C̄t, C̄_P and η (its force, moment and the case's kinematics)."""
    return power_means(case.kin, case.t, case.fx, case.fz, case.m)


def plunge_power(kin: Kinematics, t, fx, fz) -> float:
    """The plunge part ``−2⟨F̂·ṙ_p⟩`` of C̄_P of the force ``(F̂x, F̂z)`` at times ``t``."""
    zero = 0.0 * np.asarray(t, dtype=float)
    return float(np.mean(power_coefficient(fx, fz, zero, kin.plunge_rate(t), zero, kin.beta)))


def power_parts(case: xf.ReferenceCase, t, fx, fz, m) -> Tuple[float, float]:
    """The plunge part ``−2⟨F̂·ṙ_p⟩`` and the pitch part ``−2⟨M̂ θ̇⟩`` of C̄_P over a period."""
    kin, t = case.kin, np.asarray(t, dtype=float)
    zero = 0.0 * t
    return (plunge_power(kin, t, fx, fz),
            float(np.mean(power_coefficient(zero, zero, m, zero, kin.pitch_rate(t)))))


@dataclass(frozen=True)
class MomentScore:
    """A model on a case: C_m statistics, its C_m on the case's phases, its power means.

    ``parts``: the plunge and pitch parts of its C̄_P (:func:`power_parts`).
    """

    cm: ErrorStats
    cm_model: np.ndarray = field(repr=False)
    power: PowerMeans
    note: str = ''
    parts: Tuple[float, float] = (math.nan, math.nan)


def added_mass_power(kin: Kinematics, t, pivot: float = 0.25) -> float:
    """Plunge power of the added-mass force alone, ``−2⟨F̂_am·ṙ_p⟩`` over a period.

    ``F̂_am``: :func:`npam_ros.models.unsteady.added_mass_force` (Kirchhoff).
    In the small-angle limit ``F̂z ≈ (π/4)(−ḧ + θ̇ + (½ − x_p) θ̈)`` gives
    ``−(π/4) h0 θ0 k² [cos φ − (½ − x_p) k sin φ]``: the ``ḧ`` part does no
    work over a period, the pitch terms do.  ``t`` [c/U∞] spans whole
    periods on a uniform grid.
    """
    t = np.asarray(t, dtype=float)
    return plunge_power(kin, t, *added_mass_force(Motion.from_kinematics(kin, t), pivot,
                                                  kin.beta))


def score_wrench(case: xf.ReferenceCase, w: Wrench) -> MomentScore:
    """Score a model's period against a case: C_m (periodic interpolation) and power means."""
    cm = interpolate_onto(w.t, moment_coefficient(w.m), case.t, case.kin.period)
    return MomentScore(error_stats(cm, case.cm), cm, power_means(case.kin, w.t, w.fx, w.fz, w.m),
                       w.note, power_parts(case, w.t, w.fx, w.fz, w.m))


@dataclass(eq=False)
class Row:
    """A model row of the report.

    ``scores[case]``; ``constants`` how many are fitted and how (text);
    ``eligible`` whether :func:`best_model` may choose it; ``kind`` one of
    ``'LOCO'``, ``'per case'``, ``'none'`` (no constant fitted on the 18),
    ``'empirical'``; ``fitted`` the fitted values on all cases (text).
    """

    label: str
    scores: Dict[str, MomentScore] = field(default_factory=dict)
    constants: str = '0'
    eligible: bool = True
    kind: str = 'none'
    fitted: str = ''
    n_fitted: int = 0

    def mean(self, attr: str = 'eps_avg', names: Optional[Sequence[str]] = None) -> float:
        """Case mean of the C_m statistic ``attr`` (over ``names``, default every case)."""
        keys = list(self.scores) if names is None else [n for n in names if n in self.scores]
        return float(np.mean([getattr(self.scores[k].cm, attr) for k in keys])) if keys \
            else math.nan


# ---------------------------------------------------------------------------
# NPAM with a centre of pressure (ours, not the thesis's)

def chapter3_alpha(case: xf.ReferenceCase) -> np.ndarray:
    """α_eff of the DNS period as thesis chapter 3 computes it (no induced velocity) [rad]."""
    return lift_drag_from_forces(case.t, case.fx, case.fz, case.kin).alpha_eff


def fit_npam_cop(case: xf.ReferenceCase) -> Tuple[NpamCop, Dict[str, float]]:
    """NPAM's ``x_cp±`` of one case, fitted on its DNS like the thesis's Cl± (chapter 3).

    Least squares of ``C_m = (x_p − x_cp) C_N`` over the samples of each sign
    of the chapter-3 α_eff (:func:`chapter3_alpha`), ``C_N`` the DNS's
    chord-normal force: ``x_cp = x_p − Σ C_m C_N / Σ C_N²``.  A sign with
    no sample (α_eff never negative, some off-grid runs) gets the other
    sign's value.  Returns the centre of pressure and the fit's rms of C_m
    (``rms``) and samples per sign.
    """
    if case.m is None:
        raise ValueError(f'case {case.name}: m = None is invalid: allowed a history with m_hat')
    alpha = chapter3_alpha(case)
    cn = 2.0 * normal_force(case.fx, case.fz, case.kin.pitch(case.t))
    cm = case.cm
    out, counts = {}, {}
    for sign, mask in (('pos', alpha >= 0.0), ('neg', alpha < 0.0)):
        den = float(cn[mask] @ cn[mask])
        counts[sign] = int(mask.sum())
        if counts[sign] and den > 0.0:
            out[sign] = case.pivot - float(cm[mask] @ cn[mask]) / den
    if not out:
        raise ValueError(f'case {case.name}: the normal force is zero: no centre of pressure')
    pos = out.get('pos', out.get('neg'))
    neg = out.get('neg', pos)
    cop = NpamCop(case.name, pos, neg, 'fitted on the DNS of the case (chapter 3 style)')
    model = (case.pivot - cop.at(alpha)) * cn
    rms = float(np.sqrt(np.mean((model - cm) ** 2)))
    return cop, {'rms_cm': rms, 'samples_pos': counts['pos'], 'samples_neg': counts['neg']}


def fit_global_cop(cases: Sequence[xf.ReferenceCase]) -> NpamCop:
    """One ``x_cp±`` for all ``cases`` (each weighted equally), the same least squares."""
    num = {'pos': 0.0, 'neg': 0.0}
    den = {'pos': 0.0, 'neg': 0.0}
    for c in cases:
        alpha = chapter3_alpha(c)
        cn = 2.0 * normal_force(c.fx, c.fz, c.kin.pitch(c.t))
        for sign, mask in (('pos', alpha >= 0.0), ('neg', alpha < 0.0)):
            num[sign] += float((c.pivot * cn[mask] - c.cm[mask]) @ cn[mask]) / c.n
            den[sign] += float(cn[mask] @ cn[mask]) / c.n
    x = {s: num[s] / den[s] for s in num if den[s] > 0.0}
    pos = x.get('pos', x.get('neg'))
    return NpamCop('global', pos, x.get('neg', pos), 'fitted on the grid cases')


def npam_wrench(case: xf.ReferenceCase, cop: Optional[NpamCop], own: bool = True
                ) -> Optional[Wrench]:
    """NPAM Option 2, E constant, with the moment of ``cop`` (None: zero moment).

    ``own``: its constants fitted on the case (thesis chapter 3,
    :func:`npam_ros.analysis.dns_report.analyse_case`); otherwise the
    thesis's table of the nearest grid case.  None if NPAM cannot run there.
    """
    if own:
        hist = case.history if case.history is not None else case.one_period_history()
        try:
            m = analyse_case(case.name, hist).models.get((2, 'constant'), {})
        except (ValueError, np.linalg.LinAlgError):
            return None
        r = m.get('result')
        if r is None:
            return None
    else:
        try:
            r = npam_predict(case.kin, nearest_case(case.kin.theta_m, case.kin.phi).coefficients,
                             2, 'constant')
        except ValueError:
            return None
    th = case.kin.pitch(r.t)
    mom = (np.zeros_like(r.fx) if cop is None
           else npam_moment(r.fx, r.fz, th, r.alpha, cop, case.pivot))
    return Wrench(r.t, r.fx, r.fz, mom)


# ---------------------------------------------------------------------------
# Extended model: the moment's constants

@dataclass(frozen=True)
class MomentSpec:
    """A variant of the extended model's moment.

    ``fit``: the moment constants fitted (of :data:`MOMENT_NAMES`); the
    others keep ``fixed``'s values.  ``cop_law``: ``'sin2'`` or
    ``'abs_sin'``.  ``measured``: take ``xcp0, xcp_sep`` from the runs at rest
    (:func:`measured_centre_of_pressure`) instead of ``fixed``.
    """

    label: str
    fit: Tuple[str, ...] = ()
    fixed: Dict[str, float] = field(default_factory=dict)
    cop_law: str = 'sin2'
    measured: bool = False


EXTENDED_MOMENTS = (
    MomentSpec('E: non-circulatory moment, circulatory force at c/4 (theory)'),
    MomentSpec('E: + centre of pressure measured at rest', measured=True),
    MomentSpec('E: + centre of pressure fitted (x_cp0, x_sep)', fit=('xcp0', 'xcp_sep')),
    MomentSpec('E: + |sin α| law fitted', fit=('xcp0', 'xcp_sep'), cop_law='abs_sin'),
    MomentSpec('E: all three fitted (gain of the non-circulatory moment too)',
               fit=MOMENT_NAMES),
    MomentSpec('E: fixed centre of pressure fitted (x_cp0)', fit=('xcp0',)),
    MomentSpec('E: centre of pressure fitted, no non-circulatory moment',
               fit=('xcp0', 'xcp_sep'), fixed={'g_am_moment': 0.0}),
)
"""The extended model's moment with its terms switched in turn (labels of the report)."""


@dataclass(frozen=True)
class ForcePrediction:
    """A model's force over a period (``t, fx, fz``) and the moment basis of that force.

    ``basis``: :func:`npam_ros.models.unsteady.moment_basis` (the moment per
    unit value of each moment constant, and its fixed part).
    """

    t: np.ndarray
    fx: np.ndarray
    fz: np.ndarray
    basis: Dict[str, np.ndarray]
    note: str = ''


def force_prediction(case: xf.ReferenceCase, spec: xf.ModelSpec, fit: xf.FitOutcome,
                     cop_law: str = 'sin2') -> ForcePrediction:
    """The case predicted by the force fit ``fit`` and its moment basis (:func:`moment_basis`)."""
    r = xf.predict_case(case, spec, fit)
    terms = replace(spec.terms, cop_law=cop_law)
    am = r.contributions.get('added_mass', (0.0, 0.0))
    basis = moment_basis(Motion.from_kinematics(case.kin, r.t), terms, r.induced,
                         r.fx - am[0], r.fz - am[1], case.pivot, case.kin.beta)
    return ForcePrediction(r.t, r.fx, r.fz, basis, xf._note(r))


def vortex_prediction(case: xf.ReferenceCase, run, cop_law: str = 'sin2') -> ForcePrediction:
    """The vortex model's force with the extended model's moment law (:func:`moment_basis`).

    The vortex model's force less the plate's added-mass force
    (:func:`npam_ros.models.unsteady.added_mass_force`, which its impulse
    holds) acts at the centre of pressure of the law, at the quasi-steady
    α_eff (no induced velocity: the wake is resolved), plus the
    non-circulatory moment: the extended model's moment on a better force.
    """
    t, fx, fz, _ = run
    motion = Motion.from_kinematics(case.kin, t)
    ax, az = added_mass_force(motion, case.pivot, case.kin.beta)
    basis = moment_basis(motion, Terms(added_mass=True, cop_law=cop_law),
                         InducedVelocity(0.0, 0.0), fx - ax, fz - az, case.pivot,
                         case.kin.beta)
    return ForcePrediction(t, fx, fz, basis)


def moment_values(spec: MomentSpec, measured: Optional[Tuple[float, float]] = None
                  ) -> Dict[str, float]:
    """The moment constants a spec starts from: theory, its ``fixed`` ones, measured ones."""
    out = {'g_am_moment': 1.0, 'xcp0': 0.25, 'xcp_sep': 0.0}
    out.update(spec.fixed)
    if spec.measured:
        if measured is None:
            raise ValueError(f'{spec.label}: measured = None is invalid: allowed the centre '
                             'of pressure (xcp0, xcp_sep) measured at rest')
        out['xcp0'], out['xcp_sep'] = measured
    return out


def fit_moment_constants(cases: Sequence[xf.ReferenceCase],
                         preds: Dict[str, ForcePrediction], spec: MomentSpec,
                         measured: Optional[Tuple[float, float]] = None) -> Dict[str, float]:
    """The spec's moment constants fitted on ``cases`` by linear least squares on C_m.

    ``M̂ = B_fixed + Σ c_j B_j`` (:func:`npam_ros.models.unsteady.moment_basis`)
    is linear in the constants; each case weighs the same (rows scaled by
    ``1/√n``).  Constants not in ``spec.fit`` keep :func:`moment_values`.
    """
    values = moment_values(spec, measured)
    names = [n for n in spec.fit if n in MOMENT_NAMES]
    if not names:
        return values
    rows, rhs = [], []
    for c in cases:
        b = preds[c.name].basis
        known = b['fixed'] + sum(values[k] * b[k] for k in MOMENT_NAMES
                                 if k in b and k not in names)
        cols = [np.interp(c.t, preds[c.name].t, b.get(k, 0.0 * known),
                          period=c.kin.period) for k in names]
        w = 1.0 / math.sqrt(c.n)
        rows.append(w * np.column_stack(cols))
        rhs.append(w * (c.m - np.interp(c.t, preds[c.name].t, known, period=c.kin.period)))
    x, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
    values.update({n: float(v) for n, v in zip(names, x)})
    return values


def extended_wrench(pred: ForcePrediction, values: Dict[str, float]) -> Wrench:
    """The extended model's force and its moment with the constants ``values``."""
    b = pred.basis
    m = b['fixed'] + sum(values[k] * b[k] for k in MOMENT_NAMES if k in b)
    return Wrench(pred.t, pred.fx, pred.fz, m, pred.note)


def measured_centre_of_pressure(paths: Sequence, law: str = 'sin2', pivot: float = 0.25
                                ) -> Tuple[Tuple[float, float], List[Dict[str, float]]]:
    """``(xcp0, xcp_sep)`` of the law through the static centres of pressure of runs at rest.

    Each run (the airfoil at rest at incidence α, e.g. ``calibration/steady-a20.csv``)
    gives ``x_cp = x_p − M̄/F̄_n`` from its last-period means (``F̄_n`` the
    chord-normal force); the law ``x_cp0 + x_sep f(α)`` is fitted through
    them by least squares.  Runs at zero incidence (no normal force) are
    skipped.  Returns the constants and each run's numbers.
    """
    pts = []
    for p in paths:
        hist = read_force_history(p)
        kin = hist.kinematics
        last = hist.t_hat >= hist.t_hat[-1] - kin.period
        fn = float(np.mean(normal_force(hist.fx_hat[last], hist.fz_hat[last], kin.theta_m)))
        if hist.m_hat is None or abs(fn) < 1e-6:
            continue
        mm = float(np.mean(hist.m_hat[last]))
        pts.append({'alpha_deg': math.degrees(kin.theta_m), 'fn': fn, 'm': mm,
                    'xcp': pivot - mm / fn})
    if len(pts) < 2:
        raise ValueError(f'{len(pts)} run(s) at rest with a normal force is invalid: allowed '
                         '>= 2 to measure a centre-of-pressure law')
    f = separation_shape(np.radians([p['alpha_deg'] for p in pts]), law)
    a = np.column_stack([np.ones(len(pts)), f])
    (x0, xs), *_ = np.linalg.lstsq(a, np.array([p['xcp'] for p in pts]), rcond=None)
    return (float(x0), float(xs)), pts


# ---------------------------------------------------------------------------
# The rows of the report

def _row(label, scores, **kw) -> Row:
    return Row(label, dict(scores), **kw)


def extended_rows(cases: Sequence[xf.ReferenceCase], offgrid: Sequence[xf.ReferenceCase],
                  force_spec: xf.ModelSpec, measured: Optional[Tuple[float, float]],
                  specs: Sequence[MomentSpec] = EXTENDED_MOMENTS,
                  loco: bool = True) -> Tuple[List[Row], List[Row], Dict[str, Dict]]:
    """The extended model's moment variants: LOCO rows, off-grid rows and the all-case fits.

    In each fold the force constants are fitted on the other cases
    (:func:`npam_ros.analysis.extended_fit.fit_constants`), every case is
    predicted with them, and the moment constants are fitted on the other
    cases' C_m (:func:`fit_moment_constants`); the held-out case is scored
    with both.  Off the grid: everything fitted on all ``cases``.
    """
    specs = [s for s in specs if not (s.measured and measured is None)]
    laws = sorted({s.cop_law for s in specs})
    loco_rows = {s.label: Row(s.label, kind='LOCO' if s.fit else 'none',
                              n_fitted=len(s.fit), constants=_constants_text(s))
                 for s in specs}
    folds = [(c.name, [o for o in cases if o.name != c.name]) for c in cases] if loco else []
    for held, train in folds:
        fit = xf.fit_constants(train, force_spec)
        preds = {law: {c.name: force_prediction(c, force_spec, fit, law) for c in cases}
                 for law in laws}
        for s in specs:
            vals = fit_moment_constants(train, preds[s.cop_law], s, measured)
            case = next(c for c in cases if c.name == held)
            loco_rows[s.label].scores[held] = score_wrench(
                case, extended_wrench(preds[s.cop_law][held], vals))
    fit_all = xf.fit_constants(cases, force_spec)
    every = {law: {c.name: force_prediction(c, force_spec, fit_all, law)
                   for c in list(cases) + list(offgrid)} for law in laws}
    off_rows, fitted = [], {}
    for s in specs:
        vals = fit_moment_constants(cases, every[s.cop_law], s, measured)
        fitted[s.label] = {'values': vals, 'cop_law': s.cop_law, 'force': fit_all}
        loco_rows[s.label].fitted = ', '.join(f'{k} = {vals[k]:.3f}' for k in MOMENT_NAMES)
        if not loco:
            for c in cases:
                loco_rows[s.label].scores[c.name] = score_wrench(
                    c, extended_wrench(every[s.cop_law][c.name], vals))
        off_rows.append(_row(s.label, {c.name: score_wrench(c, extended_wrench(
            every[s.cop_law][c.name], vals)) for c in offgrid},
            kind=loco_rows[s.label].kind, n_fitted=len(s.fit)))
    return list(loco_rows.values()), off_rows, fitted


def _constants_text(s: MomentSpec) -> str:
    if s.measured:
        return '0 (2 measured at rest)'
    return f'{len(s.fit)} LOCO' if s.fit else '0'


VortexRuns = Dict[str, Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def vortex_runs(cases: Sequence[xf.ReferenceCase], params: VortexParams, jobs: int = 1,
                cache=None, progress: bool = False) -> VortexRuns:
    """``{case: (t̂, F̂x, F̂z, M̂)}`` of the vortex model (:func:`vortex_fit.simulate_grid`)."""
    runs = vf.simulate_grid(cases, [params.lesp_crit], params, jobs, cache, progress)
    return {name: run for (name, _), run in runs.items()}


def vortex_row(label: str, cases: Sequence[xf.ReferenceCase], runs: VortexRuns,
               transform: Optional[Callable] = None, **kw) -> Row:
    """A row of the vortex model's runs (``transform(case, run) -> M̂`` replaces the moment)."""
    scores = {}
    for c in cases:
        t, fx, fz, m = runs[c.name]
        if transform is not None:
            m = transform(c, runs[c.name])
        scores[c.name] = score_wrench(c, Wrench(t, fx, fz, m))
    return Row(label, scores, **kw)


def vortex_split(case: xf.ReferenceCase, run) -> Tuple[np.ndarray, np.ndarray]:
    """The vortex model's moment split into the non-circulatory part and the rest.

    ``M̂_nc`` (:func:`npam_ros.models.unsteady.noncirculatory_moment`, the
    potential added-mass part booked with a circulatory force at c/4) and
    ``M̂ − M̂_nc`` (the moment of the circulation and the free vorticity).
    """
    t, _, _, m = run
    nc = noncirculatory_moment(Motion.from_kinematics(case.kin, t), case.pivot, case.kin.beta)
    return nc, m - nc


def fit_gains(cases: Sequence[xf.ReferenceCase], parts: Callable) -> np.ndarray:
    """Gains ``g`` of ``M̂ = Σ g_j P_j`` fitted on the cases' C_m (each case weighs the same).

    ``parts(case)`` returns the model's moment parts on its own times and
    those times: ``([P_j], t)``.
    """
    rows, rhs = [], []
    for c in cases:
        ps, t = parts(c)
        w = 1.0 / math.sqrt(c.n)
        rows.append(w * np.column_stack([np.interp(c.t, t, p, period=c.kin.period)
                                         for p in ps]))
        rhs.append(w * c.m)
    x, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
    return x


def gain_rows(label: str, cases: Sequence[xf.ReferenceCase], offgrid,
              runs: VortexRuns, parts: Callable, names: Sequence[str]
              ) -> Tuple[Row, Row, np.ndarray]:
    """An empirical calibration of the vortex moment: gains on its parts, LOCO and off the grid."""
    loco = Row(label, kind='empirical', eligible=False, constants=f'{len(names)} LOCO',
               n_fitted=len(names))
    for c in cases:
        g = fit_gains([o for o in cases if o.name != c.name], parts)
        ps, t = parts(c)
        t_, fx, fz, _ = runs[c.name]
        loco.scores[c.name] = score_wrench(c, Wrench(t_, fx, fz, sum(
            gi * p for gi, p in zip(g, ps))))
    g = fit_gains(cases, parts)
    loco.fitted = ', '.join(f'{n} = {v:.3f}' for n, v in zip(names, g))
    off = Row(label, kind='empirical', eligible=False, n_fitted=len(names))
    for c in offgrid:
        ps, t = parts(c)
        t_, fx, fz, _ = runs[c.name]
        off.scores[c.name] = score_wrench(c, Wrench(t_, fx, fz, sum(
            gi * p for gi, p in zip(g, ps))))
    return loco, off, g


VORTEX_LAWS = (
    MomentSpec('vortex force + moment law: centre of pressure fitted (x_cp0, x_sep)',
               fit=('xcp0', 'xcp_sep')),
    MomentSpec('vortex force + moment law: all three fitted', fit=MOMENT_NAMES),
    MomentSpec('vortex force + moment law: centre of pressure fitted, no non-circulatory '
               'moment', fit=('xcp0', 'xcp_sep'), fixed={'g_am_moment': 0.0}),
)
"""The extended model's moment law on the vortex model's force (:func:`vortex_prediction`)."""


def law_rows(cases: Sequence[xf.ReferenceCase], offgrid: Sequence[xf.ReferenceCase],
             preds: Dict[str, ForcePrediction], specs: Sequence[MomentSpec]
             ) -> Tuple[List[Row], List[Row]]:
    """Rows of a moment law on fixed forces ``preds`` (no force constant): LOCO, off the grid."""
    loco_rows, off_rows = [], []
    for s in specs:
        row = Row(s.label, kind='LOCO' if s.fit else 'none', n_fitted=len(s.fit),
                  constants=_constants_text(s))
        for c in cases:
            vals = fit_moment_constants([o for o in cases if o.name != c.name], preds, s)
            row.scores[c.name] = score_wrench(c, extended_wrench(preds[c.name], vals))
        vals = fit_moment_constants(cases, preds, s)
        row.fitted = ', '.join(f'{k} = {vals[k]:.3f}' for k in MOMENT_NAMES)
        off = Row(s.label, kind=row.kind, n_fitted=row.n_fitted)
        for c in offgrid:
            off.scores[c.name] = score_wrench(c, extended_wrench(preds[c.name], vals))
        loco_rows.append(row)
        off_rows.append(off)
    return loco_rows, off_rows


# ---------------------------------------------------------------------------
# The vortex force with its pitch-coupled added mass at a fitted gain

PITCH_GAIN = 'vortex force, pitch added mass at gain γ fitted'
"""Label stem of the rows whose vortex force holds the pitch added mass at a gain γ."""


def pitch_gain_label(spec: MomentSpec) -> str:
    """The label of a moment law's row on the force with its pitch added mass at gain γ."""
    return f'{PITCH_GAIN} + {spec.label[len("vortex force + "):]}'


def with_pitch_gain(case: xf.ReferenceCase, run, gamma: float):
    """``run`` (t̂, F̂x, F̂z, M̂) with its pitch-coupled added mass at gain ``gamma``.

    ``F̂ = F̂_vortex + (γ − 1) F̂_p``, ``F̂_p`` of
    :func:`npam_ros.models.unsteady.pitch_added_mass_force` (which the
    vortex model's impulse holds at γ = 1, theory).  The moment is kept.
    """
    t, fx, fz, m = run
    return (t, *with_pitch_added_mass(Motion.from_kinematics(case.kin, t), fx, fz, gamma,
                                      case.pivot, case.kin.beta), m)


def fit_pitch_gain(cases: Sequence[xf.ReferenceCase], runs: VortexRuns) -> float:
    """γ of ``F̂_vortex + (γ − 1) F̂_p`` by linear least squares on the cases' (F̂x, F̂z).

    Each case weighs the same (its rows scaled by ``1/√n``); the model is
    interpolated periodically onto the case's phases.
    """
    num = den = 0.0
    for c in cases:
        t, fx, fz, _ = runs[c.name]
        px, pz = pitch_added_mass_force(Motion.from_kinematics(c.kin, t), c.pivot, c.kin.beta)
        on = [np.interp(c.t, t, y, period=c.kin.period) for y in (fx, fz, px, pz)]
        num += float(np.dot(c.fx - on[0], on[2]) + np.dot(c.fz - on[1], on[3])) / c.n
        den += float(np.dot(on[2], on[2]) + np.dot(on[3], on[3])) / c.n
    return 1.0 + num / den


def in_phase_harmonic(kin: Kinematics, t, f) -> float:
    """First-harmonic coefficient of ``f`` in phase with the plunge rate ḣ ∝ cos(k t̂).

    ``2⟨f cos(k t̂)⟩`` over a uniformly sampled period: for β = 0 the plunge
    power ``−2⟨F̂z ḣ⟩`` is ``−h0 k`` times that of F̂z.
    """
    t = np.asarray(t, dtype=float)
    return float(2.0 * np.mean(np.asarray(f, dtype=float) * np.cos(kin.k * t)))


def above_harmonic(kin: Kinematics, t, y, harmonics: int) -> np.ndarray:
    """``y`` less its least-squares Fourier series of harmonics 0 … ``harmonics`` of k t̂.

    ``t`` [c/U∞] spans one period; the mean |result| is the ε_avg that a
    model exact in those harmonics and without the rest would score.
    """
    a = harmonic_columns(kin, t, harmonics)
    coef, *_ = np.linalg.lstsq(a, np.asarray(y, dtype=float), rcond=None)
    return np.asarray(y, dtype=float) - a @ coef


def harmonic_columns(kin: Kinematics, t, harmonics: int) -> np.ndarray:
    """``[1, cos k t̂, sin k t̂, …, cos H k t̂, sin H k t̂]`` as columns, ``H = harmonics``."""
    t = np.asarray(t, dtype=float)
    cols = [np.ones_like(t)] + [f(n * kin.k * t) for n in range(1, harmonics + 1)
                                for f in (np.cos, np.sin)]
    return np.column_stack(cols)


def cop_ceiling(case: xf.ReferenceCase, harmonics: int, free_added_mass: bool = False
                ) -> float:
    """ε_avg(C_m) of the best centre of pressure free in phase, fitted on the case itself.

    The DNS's own chord-normal force less the plate's added mass,
    ``F̂_n = (F̂ − F̂_am)·e_n`` (:func:`npam_ros.models.unsteady.added_mass_force`),
    acts at ``x_cp(t̂) = a_0 + Σ_{j ≤ H} (a_j cos j k t̂ + b_j sin j k t̂)``
    (``H = harmonics``): ``M̂ = (x_p − x_cp) F̂_n`` (:mod:`npam_ros.models.moment`),
    with ``free_added_mass`` plus a free gain on each term of the
    non-circulatory moment (:func:`npam_ros.models.unsteady.noncirculatory_moment_parts`).
    The coefficients are fitted by linear least squares on the case's own
    C_m: no law of that form, with any force, does better on the case — a
    bound, not a model.
    """
    motion = Motion.from_kinematics(case.kin, case.t)
    ax, az = added_mass_force(motion, case.pivot, case.kin.beta)
    fn = normal_force(case.fx - ax, case.fz - az, motion.theta)
    cols = -fn[:, None] * harmonic_columns(case.kin, case.t, harmonics)
    if free_added_mass:
        parts = noncirculatory_moment_parts(motion, case.pivot, case.kin.beta)
        cols = np.column_stack([cols, *parts])
    coef, *_ = np.linalg.lstsq(cols, case.m - case.pivot * fn, rcond=None)
    m = case.pivot * fn + cols @ coef
    return float(np.mean(np.abs(moment_coefficient(m) - case.cm)))


def ceiling_lines(cases: Sequence[xf.ReferenceCase]) -> List[str]:
    """Markdown: the 18-case mean of :func:`cop_ceiling` for H = 0 … 3, with and without gains."""
    lines = ['How far a centre of pressure can go: the DNS\'s own normal force (less its '
             'added mass) at a centre of pressure free in phase (a Fourier series of '
             'harmonics 0 … H), fitted on each case itself (`cop_ceiling`; 2H + 1 '
             'constants per case, in-sample): no law M̂ = (x_p − x_cp) F̂_n on any force '
             'does better; the last column also frees a gain on each of the three terms of '
             'the non-circulatory moment.', '',
             '| H | x_cp(t̂) free, 18-case mean ε_avg C_m | + free non-circulatory gains |',
             '|---|---|---|']
    for h in (0, 1, 2, 3):
        a = np.mean([cop_ceiling(c, h) for c in cases])
        b = np.mean([cop_ceiling(c, h, free_added_mass=True) for c in cases])
        lines.append(f'| {h} | {a:.3f} | {b:.3f} |')
    return lines


def harmonic_lines(cases: Sequence[xf.ReferenceCase], best: Row) -> List[str]:
    """Markdown: how much of the DNS's C_m lies above each harmonic, and the best model's error."""
    lines = ['How much of the DNS\'s C_m lies above the first harmonics: the 18-case mean '
             'ε_avg of a model exact in harmonics 0 … H of the flapping frequency and '
             'without the rest (`above_harmonic`), and the best model\'s error split the '
             'same way:', '',
             '| H | DNS content above H | best model: error in 0 … H | error above H |',
             '|---|---|---|---|']
    for h in (1, 2, 3, 4):
        dns, low, high = [], [], []
        for c in cases:
            if c.name not in best.scores:
                continue
            e = best.scores[c.name].cm_model - c.cm
            above = above_harmonic(c.kin, c.t, e, h)
            dns.append(np.mean(np.abs(above_harmonic(c.kin, c.t, c.cm, h))))
            high.append(np.mean(np.abs(above)))
            low.append(np.mean(np.abs(e - above)))
        lines.append(f'| {h} | {np.mean(dns):.3f} | {np.mean(low):.3f} | {np.mean(high):.3f} |')
    return lines


def pitch_gain_rows(cases: Sequence[xf.ReferenceCase], offgrid: Sequence[xf.ReferenceCase],
                    runs: VortexRuns, specs: Sequence[MomentSpec]) -> Dict[str, object]:
    """The vortex moment laws on the force with its pitch added mass at a fitted gain γ.

    Leave one case out: γ (:func:`fit_pitch_gain`) and the law's constants
    are fitted on the other cases, the case is scored; off the grid with
    both fitted on every case.  Returns ``rows``, ``off_rows`` (lists, one
    per spec, as ``specs``), ``gamma`` (on every case), ``gammas`` (per fold), ``values``
    (per spec, its law's constants on every case at ``gamma``) and ``force``
    (per case, the LOCO force's :func:`extended_fit.score`).
    """
    gammas = {c.name: fit_pitch_gain([o for o in cases if o.name != c.name], runs)
              for c in cases}
    gamma = fit_pitch_gain(cases, runs)
    rows = [Row(pitch_gain_label(s), kind='LOCO',
                n_fitted=1 + len(s.fit), constants=f'{1 + len(s.fit)} LOCO') for s in specs]
    force = {}
    for c in cases:
        g = gammas[c.name]
        preds = {o.name: vortex_prediction(o, with_pitch_gain(o, runs[o.name], g))
                 for o in cases}
        others = [o for o in cases if o.name != c.name]
        t, fx, fz, _ = with_pitch_gain(c, runs[c.name], g)
        force[c.name] = xf.score(c, t, thrust_coefficient(fx), vertical_coefficient(fz))
        for row, spec in zip(rows, specs):
            vals = fit_moment_constants(others, preds, spec)
            row.scores[c.name] = score_wrench(c, extended_wrench(preds[c.name], vals))
    preds = {o.name: vortex_prediction(o, with_pitch_gain(o, runs[o.name], gamma))
             for o in list(cases) + list(offgrid)}
    off_rows, values = [], []
    for row, spec in zip(rows, specs):
        vals = fit_moment_constants(cases, preds, spec)
        values.append(vals)
        row.fitted = f'γ = {gamma:.3f}, ' + ', '.join(f'{k} = {vals[k]:.3f}'
                                                      for k in MOMENT_NAMES)
        off = Row(row.label, kind=row.kind, n_fitted=row.n_fitted)
        for c in offgrid:
            off.scores[c.name] = score_wrench(c, extended_wrench(preds[c.name], vals))
        off_rows.append(off)
    return {'rows': rows, 'off_rows': off_rows, 'gamma': gamma, 'gammas': gammas,
            'specs': list(specs), 'values': values, 'force': force}


def pitch_lines(cases: Sequence[xf.ReferenceCase], runs: VortexRuns,
                pitch: Dict[str, object], psum: Dict[str, Dict]) -> List[str]:
    """Markdown: the in-phase first harmonic of F̂z, and the pitch added mass at a gain γ."""
    lines = ['### The pitch-coupled added mass', '',
             'The plunge power is the first harmonic of F̂z in phase with ḣ (−h0 k times its '
             'coefficient, `in_phase_harmonic`).  Per case, that coefficient of the DNS, of the '
             'vortex model, and of the pitch-coupled part of the added-mass force that the '
             'vortex model holds at theory gain (`pitch_added_mass_force`, Kirchhoff: (π/4)[ḣ θ̇ '
             'sin(θ−β) + θ̇ cos θ + (½ − x_p) θ̈] e_n):', '',
             '| case | F̂z DNS | F̂z vortex | vortex − DNS | pitch added mass |',
             '|---|---|---|---|---|']
    for c in cases:
        t, _, fz, _ = runs[c.name]
        _, pz = pitch_added_mass_force(Motion.from_kinematics(c.kin, t), c.pivot, c.kin.beta)
        d, m, p = (in_phase_harmonic(c.kin, c.t, c.fz), in_phase_harmonic(c.kin, t, fz),
                   in_phase_harmonic(c.kin, t, pz))
        lines.append(f'| {c.name} | {d:+.3f} | {m:+.3f} | {m - d:+.3f} | {p:+.3f} |')
    gam = list(pitch['gammas'].values())
    force = pitch['force']
    ct = float(np.mean([force[c.name].ct.eps_avg for c in cases]))
    cz = float(np.mean([force[c.name].cz.eps_avg for c in cases]))
    shipped = [xf.score(c, runs[c.name][0], thrust_coefficient(runs[c.name][1]),
                        vertical_coefficient(runs[c.name][2])) for c in cases]
    ct0 = float(np.mean([r.ct.eps_avg for r in shipped]))
    cz0 = float(np.mean([r.cz.eps_avg for r in shipped]))
    lines += ['', f'The rows "{PITCH_GAIN} + …" above hold that term at a gain γ fitted by least '
              'squares on the force (F̂x, F̂z) of the other cases (leave one case out; theory 1): '
              f'γ = {pitch["gamma"]:.3f} on every case, {min(gam):.3f}–{max(gam):.3f} over the '
              f'folds.  Their force scores LOCO ε_avg Ct / Cz {ct:.3f} / {cz:.3f} against the '
              f'shipped vortex force\'s {ct0:.3f} / {cz0:.3f} (selection score Ct / 0.30 + '
              f'Cz / 0.70 {ct / 0.3 + cz / 0.7:.3f} against {ct0 / 0.3 + cz0 / 0.7:.3f}).  '
              'Their power:', '', '| row | mean rel. error C̄_P | mean \\|Δη\\| |',
              '|---|---|---|']
    for r in pitch['rows']:
        m = psum.get(r.label)
        if m is not None:
            lines.append(f'| {r.label} | {100 * m["rel_cp"]:.1f} % | {_fmt(m["eta"])} |')
    return lines


def write_power_file(path, cases: Sequence[xf.ReferenceCase], vortex: VortexParams,
                     pitch: Dict[str, object]) -> None:
    """A vortex file of the pitch-gain row best in power: parameters, γ, its moment law.

    γ and the law's constants are those fitted on every case
    (:func:`pitch_gain_rows`); the estimator runs it with ``vortex_file``.
    """
    names = [c.name for c in cases]
    summary = power_summary(cases, pitch['rows'])
    top = min(pitch['rows'], key=lambda r: power_score(summary[r.label]))
    j = pitch['rows'].index(top)
    spec, vals, gamma = pitch['specs'][j], pitch['values'][j], pitch['gamma']
    info = {'generated_by': 'npam study moment --write-vortex-power', 'variant': top.label,
            'fitted_on': names, 'rel_error_cp': summary[top.label]['rel_cp'],
            'eta_error': summary[top.label]['eta'], 'loco_eps_avg_cm': top.mean(),
            'rule': 'the pitch-gain row best in power (docs/moment_results.md); constants '
                    'on every case listed'}
    save_vortex(path, vortex, {'generated_by': info['generated_by'],
                               'params': 'those of the vortex file the study ran'})
    save_vortex_moment(path, MomentLaw(vals['xcp0'], vals['xcp_sep'], vals['g_am_moment'],
                                       spec.cop_law), info)
    save_vortex_force(path, gamma, info)


# ---------------------------------------------------------------------------
# The selection rule

ELIGIBLE = ('none', 'LOCO', 'per case')
"""Kinds of row :func:`best_model` may choose: constants measured, fitted leave one case out
(a centre of pressure, a gain of one physical term), or per case as the thesis's; not
``'empirical'`` (a gain on a whole model output, shown for scale)."""


def best_model(rows: Sequence[Row], spread: float) -> Row:
    """The best model: the rule, stated before the results (docs/moment_results.md).

    Among eligible rows (:data:`ELIGIBLE`), the lowest 18-case mean
    ε_avg(C_m) (LOCO; per-case rows in-sample).  A row with more fitted
    constants wins over one with fewer only if it is lower by more than
    ``spread`` (the numerics' and the DNS's own spread of ε_avg(C_m));
    otherwise the row with fewer constants is kept.
    """
    cand = [r for r in rows if r.eligible and r.kind in ELIGIBLE and r.scores]
    if not cand:
        raise ValueError('rows = [] is invalid: allowed at least one eligible row with scores')
    lowest = min(r.mean() for r in cand)
    near = [r for r in cand if r.mean() <= lowest + spread]
    return min(near, key=lambda r: (r.n_fitted, r.mean()))


def power_score(summary: Dict[str, float]) -> float:
    """``rel. error C̄_P / 0.10 + |Δη| / 0.05`` (means), each against its goal: lower is better."""
    if not (np.isfinite(summary['rel_cp']) and np.isfinite(summary['eta'])):
        return math.inf
    return summary['rel_cp'] / GOAL_POWER + summary['eta'] / GOAL_ETA


# ---------------------------------------------------------------------------
# Report

def _fmt(x: float, digits: int = 3) -> str:
    return '—' if x is None or not np.isfinite(x) else f'{x:.{digits}f}'


def power_table(cases: Sequence[xf.ReferenceCase], row: Row) -> Tuple[List[str], Dict]:
    """Per case: DNS and model C̄t, C̄_P, η; relative error of C̄_P and |Δη|; the means."""
    lines = ['| case | C̄t DNS | C̄t model | C̄_P DNS | C̄_P model | rel. error C̄_P | '
             'η DNS | η model | \\|Δη\\| |', '|---|---|---|---|---|---|---|---|---|']
    rel, deta = [], []
    for c in cases:
        if c.name not in row.scores:
            continue
        d, m = dns_power(c), row.scores[c.name].power
        e = abs(m.cp - d.cp) / abs(d.cp)
        rel.append(e)
        de = abs(m.eta - d.eta) if np.isfinite(m.eta) and np.isfinite(d.eta) else math.nan
        if np.isfinite(de):
            deta.append(de)
        lines.append(f'| {c.name} | {d.ct:.3f} | {m.ct:.3f} | {d.cp:.3f} | {m.cp:.3f} | '
                     f'{100 * e:.1f} % | {_fmt(d.eta)} | {_fmt(m.eta)} | {_fmt(de)} |')
    means = {'rel_cp': float(np.mean(rel)) if rel else math.nan,
             'eta': float(np.mean(deta)) if deta else math.nan, 'eta_cases': len(deta),
             'cases': len(rel)}
    lines.append(f'| **mean** | | | | | **{100 * means["rel_cp"]:.1f} %** | | | '
                 f'**{_fmt(means["eta"])}** ({len(deta)} cases) |')
    return lines, means


def power_summary(cases, rows: Sequence[Row]) -> Dict[str, Dict]:
    """Mean relative C̄_P error and mean |Δη| of every row with every case scored."""
    out = {}
    for r in rows:
        if len(r.scores) == len(cases):
            out[r.label] = power_table(cases, r)[1]
    return out


def plot_moments(case: xf.ReferenceCase, series: Dict[str, Tuple[np.ndarray, np.ndarray]],
                 path) -> str:
    """C_m over a period: the DNS (thick black) against each model ``{label: (t, C_m)}``."""
    fig, ax = plt.subplots(figsize=(9.0, 5.2))
    period = case.kin.period
    ax.plot(case.t / period, case.cm, 'k-', lw=2.2, label='DNS (OpenFOAM)')
    for label, (t, cm) in series.items():
        ph = np.mod(t, period) / period
        order = np.argsort(ph)
        ax.plot(np.append(ph[order], 1.0), np.append(np.asarray(cm)[order], cm[order][0]),
                lw=1.2, label=label)
    ax.axhline(0.0, color='0.7', lw=0.6)
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel('t / T')
    ax.set_ylabel('C_m about the pivot (nose up > 0)')
    ax.set_title(f'Case {case.name}: pitching moment over a period')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc='upper center', bbox_to_anchor=(0.5, -0.14))
    return save_figure(fig, path)


def plot_case_errors(names: Sequence[str], rows: Sequence[Row], path) -> str:
    """ε_avg(C_m) per case for ``rows`` (grouped bars)."""
    fig, ax = plt.subplots(figsize=(11.0, 3.8))
    width = 0.8 / max(1, len(rows))
    x = np.arange(len(names))
    for i, r in enumerate(rows):
        ax.bar(x + i * width - 0.4 + width / 2,
               [r.scores[n].cm.eps_avg if n in r.scores else np.nan for n in names],
               width, label=f'{r.label} ({r.mean():.3f})')
    ax.axhline(GOAL_CM, color='k', ls='--', lw=0.8, label=f'goal {GOAL_CM}')
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=45, fontsize=8)
    ax.set_ylabel('ε_avg(C_m)')
    ax.legend(fontsize=7)
    ax.grid(True, axis='y', alpha=0.3)
    return save_figure(fig, path)


def plot_power(cases: Sequence[xf.ReferenceCase], rows: Sequence[Row], path) -> str:
    """C̄_P and η of each row against the DNS's, per case (the diagonal is agreement)."""
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.6))
    d = [dns_power(c) for c in cases]
    for r in rows:
        p = [r.scores[c.name].power for c in cases if c.name in r.scores]
        dd = [x for c, x in zip(cases, d) if c.name in r.scores]
        axes[0].plot([x.cp for x in dd], [x.cp for x in p], 'o', ms=4, label=r.label)
        axes[1].plot([x.eta for x in dd], [x.eta for x in p], 'o', ms=4, label=r.label)
    for ax, name in zip(axes, ('C̄_P', 'η')):
        lo = min(ax.get_xlim()[0], ax.get_ylim()[0])
        hi = max(ax.get_xlim()[1], ax.get_ylim()[1])
        ax.plot([lo, hi], [lo, hi], 'k-', lw=0.6)
        ax.set_xlabel(f'{name}, DNS')
        ax.set_ylabel(f'{name}, model')
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=6, loc='upper left')
    return save_figure(fig, path)


def _fine_cases(reference_dir, cases: Sequence[xf.ReferenceCase]):
    """``(L0 case, L1 case)`` pairs of the cases also run on the finer mesh (``studies/L1``)."""
    study = Path(reference_dir) / 'studies' / 'L1'
    for c in cases:
        p = study / f'{c.name}.csv'
        if p.exists():
            yield c, xf.reference_case(c.name, read_force_history(p), c.pivot, kin=c.kin)


def mesh_spread(reference_dir, cases: Sequence[xf.ReferenceCase]) -> Dict[str, float]:
    """ε_avg(C_m) between the finer mesh L1 and our L0 per case (``studies/L1``), where run."""
    return {c.name: float(np.mean(np.abs(interpolate_onto(fine.t, fine.cm, c.t, c.kin.period)
                                         - c.cm)))
            for c, fine in _fine_cases(reference_dir, cases) if fine.m is not None}


def mesh_power(reference_dir, cases: Sequence[xf.ReferenceCase]
               ) -> Dict[str, Tuple[PowerMeans, PowerMeans]]:
    """``{case: (L0, L1)}`` power means of the DNS on both meshes, where L1 was run.

    C̄_P and η of each mesh's phase-averaged period (:func:`dns_power`): the
    reference's own uncertainty in the power the models are judged by.
    """
    return {c.name: (dns_power(c), dns_power(fine))
            for c, fine in _fine_cases(reference_dir, cases) if fine.m is not None}


def finest_power_error(mesh: Dict[str, Tuple[PowerMeans, PowerMeans]],
                       dns: Dict[str, PowerMeans], model: Dict[str, PowerMeans]
                       ) -> Tuple[float, float]:
    """Mean relative |C̄_P error| of ``model`` over ``dns``'s cases: ``(against L0, finest)``.

    "Finest": each case's L1 run where ``mesh`` has one, its L0 run elsewhere
    (``dns``).  Cases without a model value are left out; NaN without any.
    """
    names = [n for n in dns if n in model]
    if not names:
        return math.nan, math.nan

    def err(ref: PowerMeans, n: str) -> float:
        return abs(model[n].cp - ref.cp) / abs(ref.cp)
    return (float(np.mean([err(dns[n], n) for n in names])),
            float(np.mean([err(mesh[n][1] if n in mesh else dns[n], n) for n in names])))


def mesh_power_lines(mesh: Dict[str, Tuple[PowerMeans, PowerMeans]],
                     model: Dict[str, PowerMeans], label: str,
                     dns: Optional[Dict[str, PowerMeans]] = None) -> List[str]:
    """Markdown table: C̄_P and η on L0 and L1, and ``model``'s C̄_P error against each.

    With ``dns`` (every case's L0 power) a closing line: ``model``'s mean
    relative error against L0 and against the finest mesh run
    (:func:`finest_power_error`).
    """
    lines = [f'The DNS on the finer mesh L1 where it was run (`studies/L1`), and the relative '
             f'error of C̄_P of {label} against each mesh:', '',
             '| case | C̄_P L0 | C̄_P L1 | L1 / L0 − 1 | η L0 | η L1 | model against L0 | '
             'model against L1 |', '|---|---|---|---|---|---|---|---|']
    for name, (lo, hi) in mesh.items():
        m = model.get(name)
        err = ('—', '—') if m is None else tuple(
            f'{100 * (m.cp - d.cp) / abs(d.cp):+.1f} %' for d in (lo, hi))
        lines.append(f'| {name} | {lo.cp:.3f} | {hi.cp:.3f} | {100 * (hi.cp / lo.cp - 1):+.1f} % '
                     f'| {_fmt(lo.eta)} | {_fmt(hi.eta)} | {err[0]} | {err[1]} |')
    if dns:
        coarse, finest = finest_power_error(mesh, dns, model)
        n = len([k for k in dns if k in model])
        fine = ', '.join(k for k in mesh if k in dns and k in model)
        lines += ['', f'Mean relative error of C̄_P of {label} over the {n} cases: '
                  f'{100 * coarse:.1f} % against L0, {100 * finest:.1f} % against the finest '
                  f'mesh run (L1 for {fine}, L0 elsewhere).']
    return lines


@dataclass
class MomentStudy:
    """Every model's rows of the moment study, and what the report and shipped files need.

    Built by :func:`score_models`.  ``rows`` (18 cases, LOCO unless marked)
    and ``off_rows`` (by label, off the grid); ``cops`` NPAM's per-case
    centre of pressure and its fit (:func:`fit_npam_cop`); ``e_rows`` and
    ``e_fits`` the extended model's rows and fitted constants;
    ``measured, static`` the centre of pressure measured at rest
    (:func:`measured_centre_of_pressure`); ``spread_parts, mesh`` the
    spread of ε_avg that is not the model's; ``best, e_best, v_best`` the
    selected rows (:func:`best_model`); the vortex model's ``runs`` (grid
    and off-grid), ``preds``, ``pitch`` (:func:`pitch_gain_rows`) and
    ``v_head`` (its fitted gains).
    """

    cases: List[xf.ReferenceCase]
    offgrid: List[xf.ReferenceCase]
    rows: List[Row]
    off_rows: Dict[str, Row]
    zero: Row
    theo: Row
    npam_row: Row
    cops: Dict[str, Tuple[NpamCop, Dict[str, float]]]
    e_rows: List[Row]
    e_fits: Dict[str, Dict]
    measured: Optional[Tuple[float, float]]
    static: List[Dict[str, float]]
    spread_parts: Dict[str, float]
    mesh: Dict[str, float]
    spread: float
    best: Row
    e_best: Row
    v_best: Optional[Row] = None
    vortex: Optional[VortexParams] = None
    runs: VortexRuns = field(default_factory=dict)
    preds: Dict[str, ForcePrediction] = field(default_factory=dict)
    pitch: Optional[Dict[str, object]] = None
    v_head: Dict[str, object] = field(default_factory=dict)
    reference_dir: Optional[object] = None

    @property
    def names(self) -> List[str]:
        """The grid cases' names."""
        return [c.name for c in self.cases]

    @property
    def off_names(self) -> List[str]:
        """The off-grid runs' names."""
        return [c.name for c in self.offgrid]

    @property
    def best_off(self) -> Optional[Row]:
        """The best model's off-grid row (None if it has none)."""
        return self.off_rows.get(self.best.label)

    def best_off_mean(self) -> float:
        """The best model's off-grid mean ε_avg(C_m) (NaN without off-grid scores)."""
        o = self.best_off
        return o.mean(names=self.off_names) if o is not None and self.off_names and o.scores \
            else math.nan


def baseline_rows(cases: Sequence[xf.ReferenceCase], offgrid: Sequence[xf.ReferenceCase]
                  ) -> Tuple[Row, Row, Row, Row]:
    """The thesis (zero moment, NPAM's force) and Theodorsen (1935): grid and off-grid rows."""
    zero, zero_off = Row('zero moment (the thesis: NPAM has none)'), Row('zero')
    theo = Row('Theodorsen (1935)', constants='0')
    theo_off = Row('Theodorsen (1935)')
    for c, target in [(c, 'grid') for c in cases] + [(c, 'off') for c in offgrid]:
        w = npam_wrench(c, None, own=target == 'grid')
        if w is None:                   # NPAM cannot run there: zero moment, NPAM-free power
            w = Wrench(c.t, c.fx * np.nan, c.fz * np.nan, 0.0 * c.t)
        (zero if target == 'grid' else zero_off).scores[c.name] = score_wrench(c, w)
        r = theodorsen_garrick(c.kin, c.t, c.pivot)
        (theo if target == 'grid' else theo_off).scores[c.name] = score_wrench(
            c, Wrench(r.t, r.fx, r.fz, r.m))
    return zero, zero_off, theo, theo_off


def npam_rows(cases: Sequence[xf.ReferenceCase], offgrid: Sequence[xf.ReferenceCase]
              ) -> Tuple[List[Row], Dict[str, Row], Dict[str, Tuple[NpamCop, Dict[str, float]]]]:
    """NPAM with a centre of pressure (ours): per case in-sample, and one for all cases LOCO.

    Off the grid a run takes its nearest grid case's centre of pressure, or
    the one fitted on every case.  Returns the rows, the off-grid rows by
    label and the per-case fits (:func:`fit_npam_cop`).
    """
    cops = {c.name: fit_npam_cop(c) for c in cases}
    per_case = Row('NPAM Opt 2 + x_cp± per case (ours, not the thesis\'s)', kind='per case',
                   constants='2 per case (in-sample)', n_fitted=2 * len(cases))
    glob = Row('NPAM Opt 2 + one x_cp± for all cases (LOCO)', kind='LOCO', constants='2 LOCO',
               n_fitted=2)
    for c in cases:
        for row, cop in ((per_case, cops[c.name][0]),
                         (glob, fit_global_cop([o for o in cases if o.name != c.name]))):
            w = npam_wrench(c, cop)
            if w is not None:
                row.scores[c.name] = score_wrench(c, w)
    g_all = fit_global_cop(cases)
    glob.fitted = f'x_cp+ = {g_all.xcp_pos:.3f}, x_cp− = {g_all.xcp_neg:.3f}'
    per_case_off, glob_off = Row(per_case.label), Row(glob.label)
    for c in offgrid:
        near = nearest_case(c.kin.theta_m, c.kin.phi).name
        for row, cop in ((per_case_off, cops[near][0] if near in cops else None),
                         (glob_off, g_all)):
            w = npam_wrench(c, cop, own=False) if cop is not None else None
            if w is not None:
                row.scores[c.name] = score_wrench(c, w)
    return [per_case, glob], {per_case.label: per_case_off, glob.label: glob_off}, cops


def vortex_model_rows(cases: Sequence[xf.ReferenceCase], offgrid: Sequence[xf.ReferenceCase],
                      vortex: VortexParams, jobs: int = 1, cache=None,
                      progress: bool = False) -> Dict[str, object]:
    """The vortex model's rows: its own moment, the empirical gains, the laws, the pitch gain.

    Returns ``rows``, ``off_rows`` (by label), ``runs`` (grid and off-grid),
    ``preds`` (:func:`vortex_prediction`), ``v_laws`` (the law rows by
    label), ``pitch`` (:func:`pitch_gain_rows`), ``own`` (the row of its
    own moment) and ``head`` (the empirical gains fitted on every case).
    """
    runs = vortex_runs(cases, vortex, jobs, cache, progress)
    both = {**runs, **(vortex_runs(offgrid, vortex, jobs, cache, progress) if offgrid else {})}
    own = vortex_row(VORTEX, cases, runs)
    rows, off_rows = [own], {own.label: vortex_row(own.label, offgrid, both)}
    label = 'vortex × one gain (empirical calibration)'
    lo, of, g = gain_rows(label, cases, offgrid, both,
                          lambda c: ([both[c.name][3]], both[c.name][0]), ['gain'])
    rows.append(lo)
    off_rows[label] = of
    label = 'vortex, non-circulatory and vortical parts with gains (empirical)'
    lo, of, g2 = gain_rows(label, cases, offgrid, both,
                           lambda c: (list(vortex_split(c, both[c.name])), both[c.name][0]),
                           ['g_nc', 'g_vortical'])
    rows.append(lo)
    off_rows[label] = of
    preds = {c.name: vortex_prediction(c, both[c.name]) for c in list(cases) + list(offgrid)}
    lr, lo_ = law_rows(cases, offgrid, preds, VORTEX_LAWS)
    rows += lr
    off_rows.update({r.label: r for r in lo_})
    pitch = pitch_gain_rows(cases, offgrid, both, VORTEX_LAWS)
    rows += pitch['rows']
    off_rows.update({r.label: r for r in pitch['off_rows']})
    return {'rows': rows, 'off_rows': off_rows, 'runs': both, 'preds': preds,
            'v_laws': {r.label: r for r in lr}, 'pitch': pitch, 'own': own,
            'head': {'gain': float(g[0]), 'split_gains': [float(x) for x in g2]}}


def score_models(cases: Sequence[xf.ReferenceCase], offgrid: Sequence[xf.ReferenceCase],
                 vortex: Optional[VortexParams] = None, calibration: Sequence = (),
                 jobs: int = 1, cache=None, sensitivity: bool = True, reference_dir=None,
                 progress: bool = False) -> MomentStudy:
    """Score every model's moment and power on the cases with a moment; select the best.

    Arguments as :func:`write_report`.  The spread of ε_avg that is not the
    model's is the larger of the DNS's mesh change (L1 against L0, where
    ``reference_dir`` has finer runs) and the vortex model's at twice the
    steps per period (``sensitivity``).
    """
    cases = [c for c in cases if c.m is not None]
    offgrid = [c for c in offgrid if c.m is not None]
    if len(cases) < 2:
        raise ValueError(f'{len(cases)} case(s) with a moment is invalid: allowed >= 2')
    zero, zero_off, theo, theo_off = baseline_rows(cases, offgrid)
    rows = [zero, theo]
    off_rows = {zero.label: zero_off, theo.label: theo_off}
    n_rows, n_off, cops = npam_rows(cases, offgrid)
    rows += n_rows
    off_rows.update(n_off)
    measured, static = None, []
    usable = [p for p in calibration if os.path.exists(p)]
    if len(usable) >= 2:
        measured, static = measured_centre_of_pressure(usable)
    ext = load_extended(None)
    e_rows, e_off, e_fits = extended_rows(cases, offgrid, xf.spec_by_label(ext.label), measured)
    rows += e_rows
    off_rows.update({r.label: r for r in e_off})
    v: Dict[str, object] = {}
    if vortex is not None:
        v = vortex_model_rows(cases, offgrid, vortex, jobs, cache, progress)
        rows += v['rows']
        off_rows.update(v['off_rows'])
    spread_parts = {}
    mesh = mesh_spread(reference_dir, cases) if reference_dir is not None else {}
    if mesh:
        spread_parts['DNS, mesh L1 against L0 (ε_avg of C_m, mean of the cases run)'] = float(
            np.mean(list(mesh.values())))
    if vortex is not None and sensitivity:
        fine = vortex_runs(cases, replace(vortex, steps_per_period=2 * vortex.steps_per_period),
                           jobs, cache, progress)
        fr = vortex_row('fine', cases, fine)
        spread_parts[f'vortex model, {2 * vortex.steps_per_period} steps per period '
                     '(18-case mean ε_avg, change)'] = abs(fr.mean() - v['own'].mean())
    spread = max(spread_parts.values()) if spread_parts else 0.0
    return MomentStudy(
        cases, offgrid, rows, off_rows, zero, theo, n_rows[0], cops, e_rows, e_fits, measured,
        static, spread_parts, mesh, spread, best_model(rows, spread),
        best_model(e_rows, spread),
        best_model(list(v['v_laws'].values()), spread) if vortex is not None else None,
        vortex, v.get('runs', {}), v.get('preds', {}), v.get('pitch'), v.get('head', {}),
        reference_dir)


def write_shipped_files(s: MomentStudy, constants_path=None, npam_cop_path=None,
                        vortex_moment_path=None, vortex_power_path=None) -> None:
    """Write the selected constants into the files given (None: not written).

    ``constants_path``: the extended model's best moment (fitted on every
    case) into that extended-model file; ``npam_cop_path``: NPAM's per-case
    centre-of-pressure table; ``vortex_moment_path``: the best moment law on
    the vortex force into that vortex file; ``vortex_power_path``: a vortex
    file of the pitch-gain row best in power (:func:`write_power_file`).
    """
    names = s.names
    if vortex_moment_path is not None and s.v_best is not None:
        spec = next(x for x in VORTEX_LAWS if x.label == s.v_best.label)
        vals = fit_moment_constants(s.cases, s.preds, spec)
        law = MomentLaw(vals['xcp0'], vals['xcp_sep'], vals['g_am_moment'], spec.cop_law)
        save_vortex_moment(vortex_moment_path, law, {
            'generated_by': 'npam study moment --write-vortex-moment', 'variant': s.v_best.label,
            'fitted_on': names, 'loco_eps_avg_cm': s.v_best.mean(),
            'rule': 'the best moment law on the vortex force by the rule of '
                    'docs/moment_results.md; constants on every case listed'})
    if vortex_power_path is not None and s.pitch is not None:
        write_power_file(vortex_power_path, s.cases, s.vortex, s.pitch)
    if constants_path is not None:
        fit = s.e_fits[s.e_best.label]
        write_extended_moment(constants_path, fit['values'], fit['cop_law'], s.e_best.label,
                              names, s.e_best.mean())
    if npam_cop_path is not None:
        write_npam_cop_table(npam_cop_path, [(s.cops[n][0], s.cops[n][1]) for n in names], [
            "npam_ros: NPAM's centre of pressure per case (ours, not the thesis's)",
            'fitted by npam study moment (analysis.moment_fit.fit_npam_cop) on our OpenFOAM '
            'runs (mesh L0, pivot c/4): C_m = (x_p - x_cp) C_N per sign of the chapter-3 '
            'alpha_eff, last 5 periods phase-averaged',
            'xcp_pos, xcp_neg: chords from the leading edge; rms_cm: rms of the fit in C_m'])


def rule_lines(s: MomentStudy) -> List[str]:
    """Markdown: the report's title, the selection rule, the spread, the best model, ceilings."""
    lines = [
        '# Pitching moment, power and efficiency against our Navier–Stokes runs (generated)',
        '',
        'Generated by `npam study moment` from `npam_ros/data/reference` (OpenFOAM, mesh '
        'L0, pivot c/4, last 5 periods phase-averaged; docs/cfd.md).  C_m = 2 M̂ about the '
        'pivot, nose up > 0 (docs/conventions.md); ε = |C_m,model − C_m,DNS| over one '
        'period.  The models are in docs/extended_model.md (the extended model\'s moment), '
        'docs/vortex_model.md (the vortex model\'s) and npam_ros/models/moment.py (NPAM\'s '
        'centre of pressure, ours).',
        '',
        '## The rule, stated before the results',
        '',
        f'Goal: 18-case mean ε_avg(C_m) ≤ {GOAL_CM} leave one case out for the best model, '
        f'≤ {GOAL_OFFGRID_FACTOR} × that on the off-grid runs; power C̄_P within '
        f'{100 * GOAL_POWER:.0f} % and η within {GOAL_ETA} of the DNS (means over the cases).',
        '',
        '* The best model is the lowest 18-case mean ε_avg(C_m) among the eligible rows: no '
        'constant fitted on the 18 cases, or constants fitted leave one case out that are a '
        'centre of pressure or the gain of one physical term (theory value ¼ or 1), or NPAM '
        'constants per case as the thesis fits its own (in-sample, marked).  A row with more '
        'fitted constants wins over one with fewer only if it is lower by more than the '
        f'spread below ({s.spread:.3f}).',
        '* Empirical calibrations (a gain on a whole model output) are not eligible: they are '
        'shown to measure how far the shape is right.',
        '* The extended model\'s shipped moment is the best of its own rows by the same rule.',
        '',
        'Spread of ε_avg(C_m) that is not the model\'s:', '',
    ]
    lines += [f'* {k}: {v:.3f}' for k, v in s.spread_parts.items()]
    if s.mesh:
        lines.append('* per case, mesh L1 against L0: ' + ', '.join(
            f'{k} {v:.3f}' for k, v in s.mesh.items()))
    off = s.best_off_mean()
    lines += ['', f'**Best model: {s.best.label}** — LOCO ε_avg(C_m) '
              f'{s.best.mean(names=s.names):.3f}'
              + (f', off the grid {off:.3f}' if not math.isnan(off) else '')
              + f' (goal {GOAL_CM} / {GOAL_OFFGRID_FACTOR * GOAL_CM:.2f}).', '']
    lines += harmonic_lines(s.cases, s.best)
    return lines + [''] + ceiling_lines(s.cases)


def score_lines(s: MomentStudy) -> List[str]:
    """Markdown: the 18-case means, the constants, the static centre, the per-case tables."""
    rows, off_rows, names, off_names = s.rows, s.off_rows, s.names, s.off_names
    lines = ['## 18-case means (LOCO unless marked) and off the grid', '',
             '| model | constants | ε_avg C_m | ε_max C_m | σ C_m | off-grid ε_avg C_m |',
             '|---|---|---|---|---|---|']
    for r in rows:
        o = off_rows.get(r.label)
        off = o.mean(names=off_names) if o is not None and o.scores and len(o.scores) == len(
            off_names) else math.nan
        lines.append(f'| {r.label}{" *(not eligible)*" if not r.eligible else ""} | '
                     f'{r.constants} | **{r.mean(names=names):.3f}** | '
                     f'{r.mean("eps_max", names):.3f} | {r.mean("sigma", names):.3f} | '
                     f'{_fmt(off)} |')
    lines += ['', 'Fitted on all 18 cases (the off-grid rows use these):', '']
    lines += [f'* {r.label}: {r.fitted}' for r in rows if r.fitted]
    if s.measured is not None:
        lines += ['', 'Centre of pressure measured at rest (`calibration/steady-a*`, last period; '
                  f'law x_cp0 + x_sep sin² α: x_cp0 = {s.measured[0]:.3f}, '
                  f'x_sep = {s.measured[1]:.3f}):',
                  '', '| α | F̂_n | M̂ | x_cp |', '|---|---|---|---|']
        lines += [f'| {p["alpha_deg"]:g}° | {p["fn"]:.4f} | {p["m"]:.4f} | {p["xcp"]:.3f} |'
                  for p in s.static]
    keys = ' | '.join(_short(r.label) for r in rows)
    lines += ['', '## Per case: ε_avg(C_m) (LOCO unless marked)', '',
              f'| case | σ C_m DNS | {keys} |', '|---|---|' + '---|' * len(rows)]
    for c in s.cases:
        lines.append(f'| {c.name} | {np.std(c.cm):.3f} | ' + ' | '.join(
            _fmt(r.scores[c.name].cm.eps_avg) if c.name in r.scores else '—' for r in rows)
            + ' |')
    if s.offgrid:
        lines += ['', '## Off the grid: ε_avg(C_m) per run', '',
                  f'| run | σ C_m DNS | {keys} |', '|---|---|' + '---|' * len(rows)]
        for c in s.offgrid:
            lines.append(f'| {c.name} | {np.std(c.cm):.3f} | ' + ' | '.join(
                _fmt(off_rows[r.label].scores[c.name].cm.eps_avg)
                if r.label in off_rows and c.name in off_rows[r.label].scores else '—'
                for r in rows) + ' |')
    return lines + ['', '## Column key', ''] + [f'* {_short(r.label)}: {r.label}' for r in rows]


def power_lines(s: MomentStudy, psum: Dict[str, Dict], p_best: Row
                ) -> Tuple[List[str], Dict[str, float]]:
    """Markdown: power and efficiency of every model, per case, where the power is, the mesh.

    Returns the lines and the best model's power summary (:func:`power_table`).
    """
    best, cases = s.best, s.cases
    lines = ['## Power and efficiency', '',
             'C̄_P = −2 ⟨F̂·ṙ_p + M̂ θ̇⟩ (the power the wing supplies, over ½ρU∞³c), '
             'η = C̄t / C̄_P where both are positive; each model with its own force and moment.',
             '', '| model | mean rel. error C̄_P | mean \\|Δη\\| (cases) |', '|---|---|---|']
    for label, m in psum.items():
        lines.append(f'| {label} | {100 * m["rel_cp"]:.1f} % | {_fmt(m["eta"])} '
                     f'({m["eta_cases"]}) |')
    lines += ['', f'The model best in power (lowest mean relative error of C̄_P / '
              f'{GOAL_POWER} + mean |Δη| / {GOAL_ETA} among the eligible rows): '
              f'**{p_best.label}**.', '', f'Per case, the best model in C_m ({best.label}):',
              '']
    table, best_power = power_table(cases, best)
    lines += table
    if p_best.label != best.label:
        lines += ['', f'Per case, the model best in power ({p_best.label}):', '']
        lines += power_table(cases, p_best)[0]
    lines += ['', f'Where the power is (best model in C_m, {best.label}): the plunge part '
              '−2⟨F̂·ṙ_p⟩ and the pitch part −2⟨M̂ θ̇⟩ of C̄_P, and the plunge part of the '
              'added-mass (Kirchhoff) force alone, which the vortex and extended models have at '
              'theory gain.', '',
              '| case | plunge DNS | plunge model | model − DNS | of the model: added mass '
              '| pitch DNS | pitch model |', '|---|---|---|---|---|---|---|']
    excess, am_part = [], []
    for c in cases:
        if c.name in best.scores:
            d, m = power_parts(c, c.t, c.fx, c.fz, c.m), best.scores[c.name].parts
            am = added_mass_power(c.kin, c.t, c.pivot)
            excess.append(m[0] - d[0])
            am_part.append(am)
            lines.append(f'| {c.name} | {d[0]:.3f} | {m[0]:.3f} | {m[0] - d[0]:+.3f} | '
                         f'{am:+.3f} | {d[1]:.3f} | {m[1]:.3f} |')
    if len(excess) > 2:
        lines += ['', 'Correlation over the cases of the plunge part\'s excess (model − DNS) '
                  'with the added-mass force\'s plunge power: '
                  f'{float(np.corrcoef(excess, am_part)[0, 1]):.2f}.']
    if s.pitch is not None:
        lines += [''] + pitch_lines(cases, s.runs, s.pitch, psum)
    mp = mesh_power(s.reference_dir, cases) if s.reference_dir is not None else {}
    if mp:
        lines += [''] + mesh_power_lines(
            mp, {k: x.power for k, x in p_best.scores.items()}, f'the model best in power '
            f'({p_best.label})', {c.name: dns_power(c) for c in cases})
    return lines, best_power


def write_figures(s: MomentStudy, p_best: Row, img_dir: Path) -> List[str]:
    """The figures: C_m over a period of three cases and the off-grid runs, errors, power."""
    rows, names = s.rows, s.names
    show = [r for r in rows if r.label in (s.theo.label, s.npam_row.label, s.e_best.label,
                                           s.best.label)
            or r.label.startswith('vortex model') or r.label.startswith('vortex ×')]
    figs = []
    for c in [c for c in s.cases if c.name in ('0002', '1003', '2000')] + list(s.offgrid):
        src = rows if c.name in names else [s.off_rows.get(r.label) for r in rows]
        series = {r.label: (c.t, x.scores[c.name].cm_model) for r, x in zip(rows, src)
                  if r in show and x is not None and c.name in x.scores}
        figs.append(plot_moments(c, series, img_dir / f'moment_{c.name.replace("/", "_")}.png'))
    figs.append(plot_case_errors(names, [r for r in rows if r in show or r is s.zero],
                                 img_dir / 'moment_errors.png'))
    figs.append(plot_power(s.cases, [r for r in rows if r.label in (s.best.label, p_best.label)
                                     or r is s.zero], img_dir / 'moment_power.png'))
    return figs


def write_report(cases: Sequence[xf.ReferenceCase], offgrid: Sequence[xf.ReferenceCase],
                 out_md, img_dir, vortex: Optional[VortexParams] = None,
                 calibration: Sequence = (), jobs: int = 1, cache=None,
                 constants_path=None, npam_cop_path=None, vortex_moment_path=None,
                 sensitivity: bool = True, reference_dir=None, progress: bool = False,
                 vortex_power_path=None) -> Dict[str, object]:
    """Score every model's moment, power and efficiency; write the report and figures.

    ``vortex``: the vortex model's parameters (None: no vortex rows);
    ``calibration``: runs at rest whose static centre of pressure gives the
    measured law (:func:`measured_centre_of_pressure`); ``reference_dir``:
    where finer-mesh runs give the DNS's spread; the ``*_path`` arguments:
    :func:`write_shipped_files`.  Returns the headline numbers.
    """
    s = score_models(cases, offgrid, vortex, calibration, jobs, cache, sensitivity,
                     reference_dir, progress)
    write_shipped_files(s, constants_path, npam_cop_path, vortex_moment_path, vortex_power_path)
    img_dir, out_md = Path(img_dir), Path(out_md)
    img_dir.mkdir(parents=True, exist_ok=True)
    rel = os.path.relpath(img_dir, out_md.parent)
    psum = power_summary(s.cases, s.rows)
    p_best = min((r for r in s.rows if r.label in psum and r.eligible),
                 key=lambda r: power_score(psum[r.label]))
    power, best_power = power_lines(s, psum, p_best)
    lines = rule_lines(s) + [''] + score_lines(s) + [''] + power
    figs = write_figures(s, p_best, img_dir)
    lines += ['', '## Figures', '']
    lines += [f'![{os.path.basename(p)}]({rel}/{os.path.basename(p)})' for p in figs]
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_md.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    names, off_names = s.names, s.off_names
    head = {'best': s.best.label, 'best_loco_cm': s.best.mean(names=names),
            'best_offgrid_cm': s.best_off_mean(),
            'spread': s.spread, 'extended_shipped': s.e_best.label,
            'extended_loco_cm': s.e_best.mean(names=names),
            'power_rel_cp': best_power['rel_cp'], 'power_eta': best_power['eta'],
            'power_best': p_best.label, 'vortex_law': s.v_best.label if s.v_best else '',
            'rows': {r.label: r.mean(names=names) for r in s.rows},
            'offgrid': {k: r.mean(names=off_names) for k, r in s.off_rows.items()
                        if r.scores and off_names}, 'power': psum}
    head.update(s.v_head)
    if s.measured is not None:
        head['measured_cop'] = s.measured
    return head


def _short(label: str) -> str:
    """A short column name for a row label."""
    for prefix, specs in (('E', EXTENDED_MOMENTS), ('V+law', VORTEX_LAWS)):
        labels = [x.label for x in specs]
        if label in labels:
            return f'{prefix}{1 + labels.index(label)}'
    pitch = [pitch_gain_label(x) for x in VORTEX_LAWS]
    if label in pitch:
        return f'Vγ+law{1 + pitch.index(label)}'
    for key, short in (('zero', 'zero'), ('Theodorsen', 'Theod.'), ('per case', 'NPAM+CoP'),
                       ('one x_cp', 'NPAM+CoP glob.'), ('× one gain', 'V×g'),
                       ('vortical parts', 'V split'), ('vortex model', 'vortex')):
        if key in label:
            return short
    return label[:10]


def write_extended_moment(path, values: Dict[str, float], cop_law: str, label: str,
                          fitted_on: Sequence[str], loco: float) -> str:
    """Write the moment constants into the extended-model file at ``path`` (the rest kept).

    The file's force model and its provenance stay; ``g_am_moment``,
    ``xcp0``, ``xcp_sep`` and ``cop_law`` are replaced and the provenance
    gains a ``moment`` entry saying how they were chosen.
    """
    ext = load_extended(str(path) if os.path.exists(path) else None)
    model = ext.model
    consts = replace(model.constants, **{k: float(values[k]) for k in MOMENT_NAMES})
    model = ExtendedModel(consts, replace(model.terms, cop_law=cop_law), model.pivot)
    prov = dict(ext.provenance)
    prov['moment'] = {'generated_by': 'npam study moment --write-constants',
                      'variant': label, 'fitted_on': list(fitted_on),
                      'loco_eps_avg_cm': loco,
                      'rule': 'the best extended moment variant by the rule of '
                              'docs/moment_results.md; constants on every case listed'}
    return save_extended(str(path), ext.label, model, ext.fitted_on, prov)


__all__ = ['GOAL_CM', 'GOAL_POWER', 'GOAL_ETA', 'Wrench', 'PowerMeans', 'power_means',
           'dns_power', 'MomentScore', 'score_wrench', 'Row', 'fit_npam_cop', 'fit_global_cop',
           'npam_wrench', 'MomentSpec', 'EXTENDED_MOMENTS', 'force_prediction',
           'fit_moment_constants', 'extended_wrench', 'measured_centre_of_pressure',
           'extended_rows', 'vortex_runs', 'vortex_row', 'vortex_split', 'fit_gains',
           'best_model', 'power_table', 'power_score', 'write_report',
           'write_extended_moment']
