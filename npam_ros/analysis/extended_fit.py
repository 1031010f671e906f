r"""Fitting the extended model's global constants on reference force histories.

The extended model (:mod:`npam_ros.models.unsteady`) is linear in its constants
once the induced velocity is fixed: ``F̂(t) = Σ_j c_j B_j(t)`` with the basis
forces ``B_j`` of :func:`npam_ros.models.unsteady.motion_basis`.  The fit therefore:

1. phase-averages each reference onto one period (as ``npam report`` does,
   thesis §3.2.1) — :func:`reference_case`;
2. takes the induced velocity of each case from its reference mean forces
   (eq. 2.76, the NPAM Option 1 input) so the problem stays linear;
3. solves one linear least-squares problem for the constants shared by all
   cases, minimising ``Σ_cases (1/n) Σ_samples (ΔCt² + ΔCz²)`` (every case
   weighs the same) — :func:`fit_constants`.  A constant can be made a
   linear function of the mean pitch, ``c = c0 + c1 θm`` [θm in rad]
   (``ModelSpec.theta_m_linear``) — still global, no per-case table.

Predictions for the statistics use the self-consistent induced velocity
(NPAM Option 2 style: the case's own reference means are *not* used), so a
held-out case is predicted from its kinematics alone —
:func:`leave_one_out`.  Statistics are those of the thesis
(:func:`npam_ros.analysis.statistics.compare_coefficients`: ε_avg, ε_max, σ of
``|model − reference|`` for Ct and Cz).

Baselines in the same table: NPAM Option 1 and 2 with both E models, with
constants fitted per case by the thesis's chapter-3 procedure
(:func:`npam_ros.analysis.dns_report.analyse_case`, in-sample by construction), and
the Theodorsen–Garrick linear theory (no constants).

Command line (writes a Markdown table and figures)::

    npam study extended --reference-dir npam_ros/data/reference \\
        --out docs/extended_results.md --img docs/img/extended
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
import os
from pathlib import Path
import re
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from npam_ros.analysis.dns_report import analyse_case, load_references
from npam_ros.analysis.plotting import plot_ct_cz, plt, save_figure
from npam_ros.analysis.statistics import (compare_coefficients, error_stats, ErrorStats,
                                          interpolate_onto)
from npam_ros.core.conventions import ForceCoefficients, moment_coefficient
from npam_ros.core.kinematics import Kinematics
from npam_ros.io.force_history import ForceHistory, phase_average, whole_periods
from npam_ros.models.cases import nearest_case
from npam_ros.models.constants import DEFAULT_PATH, save_extended
from npam_ros.models.momentum import induced_velocity, InducedVelocity, MomentumDomainError
from npam_ros.models.npam import predict as npam_predict
from npam_ros.models.unsteady import (ExtendedConstants, ExtendedModel, ExtendedResult, Terms,
                                      theodorsen_garrick)

DEFAULT_PIVOT = 0.25
"""Pitch axis of our OpenFOAM runs, x_p/c (docs/cfd.md)."""


# ---------------------------------------------------------------------------
# Reference data

@dataclass(frozen=True)
class ReferenceCase(ForceCoefficients):
    """One period of a reference force history on the uniform grid ``kin.period_samples(n)``.

    ``fx, fz`` are F̂ = F/(ρ U∞² c); ``mean_forces`` (F̄x, F̄z) is what the
    fit computes the induced velocity from (default: the reference means);
    ``pivot`` the pitch axis x_p/c of the simulation; ``m`` the pitching
    moment about it, ``M̂ = M/(ρ U∞² c²)``, nose up > 0 (None when the
    history has none).
    """

    name: str
    kin: Kinematics
    fx: np.ndarray
    fz: np.ndarray
    mean_forces: Optional[Tuple[float, float]] = None
    pivot: float = DEFAULT_PIVOT
    history: Optional[ForceHistory] = field(default=None, repr=False, compare=False)
    m: Optional[np.ndarray] = field(default=None, repr=False, compare=False)

    @property
    def cm(self) -> Optional[np.ndarray]:
        """``C_m = 2 M̂`` of the period, or None."""
        return None if self.m is None else moment_coefficient(self.m)

    @property
    def n(self) -> int:
        """Samples in the period."""
        return int(self.fx.size)

    @property
    def t(self) -> np.ndarray:
        """Sample times [c/U∞], ``j T̂/n``."""
        return self.kin.period_samples(self.n)

    @property
    def means(self) -> Tuple[float, float]:
        """Mean forces used for the induced velocity."""
        if self.mean_forces is not None:
            return float(self.mean_forces[0]), float(self.mean_forces[1])
        return float(self.fx.mean()), float(self.fz.mean())

    def one_period_history(self) -> ForceHistory:
        """The period as a :class:`ForceHistory` (for the NPAM baselines)."""
        return ForceHistory(t_hat=self.t, fx_hat=self.fx, fz_hat=self.fz,
                            metadata={'case': self.name}, kinematics=self.kin)


def reference_case(name: str, history: ForceHistory, pivot: float = DEFAULT_PIVOT,
                   n_periods: int = 5, kin: Optional[Kinematics] = None) -> ReferenceCase:
    """Phase-average the last (up to) ``n_periods`` whole periods onto the native grid.

    The first period of a run started from rest (its start-up) is averaged
    only when it is the run's only whole period: a run of 3 periods is
    averaged over its second and third.
    """
    kin = kin or history.kinematics
    if kin is None:
        raise ValueError(f'case {name}: kinematics = None is invalid: allowed a history with '
                         'kinematics metadata or kin=')
    dt = float(np.median(np.diff(history.t_hat)))
    n_bins = max(64, int(round(kin.period / dt)))
    m0, m1 = whole_periods(history, kin.period)
    start_up = 1 if m0 == 0 and m1 - m0 >= 2 else 0
    n = min(int(n_periods), m1 - m0 - start_up)
    if n < 1:
        raise ValueError(f'case {name}: {m1 - m0} whole periods is invalid: allowed >= 1')
    one = phase_average(history, kin.period, n_bins=n_bins, n_periods=n)
    return ReferenceCase(name, kin, one.fx_hat, one.fz_hat, None, pivot, history, one.m_hat)


def load_reference_cases(directory, pivot: Optional[float] = None,
                         names: Optional[Sequence[str]] = None) -> List[ReferenceCase]:
    """Every ``<case>.csv`` of the 18-case grid found in ``directory`` (pivot from its json).

    ``names``: other cases to look for; ``()`` loads every ``*.csv`` there
    (the off-grid validation cases of ``reference/offgrid``).
    """
    out = []
    for name, (hist, prov) in load_references(directory, names).items():
        p = pivot if pivot is not None else float(prov.get('pivot_x_over_c',
                                                           prov.get('pivot', DEFAULT_PIVOT)))
        out.append(reference_case(name, hist, p))
    return out


# ---------------------------------------------------------------------------
# Specification and fit

@dataclass(frozen=True)
class ModelSpec:
    """An extended-model variant and which of its constants are fitted.

    ``fit`` defaults to every constant the terms use; the others keep their
    values in ``fixed`` (e.g. ``g_am = g_rot = 1``, the theory).  Names in
    ``theta_m_linear`` become ``c0 + c1 θm`` (two fitted numbers, the
    second called ``<name>_tm``).  ``tied`` pairs ``(follower, leader)``
    make the follower equal to the leader (e.g. ``('cl_neg', 'cl_pos')``:
    one lift constant for both signs of α, no jump at α = 0).  ``prior``
    maps a fitted number to ``(value, weight)``: a ridge penalty
    ``weight (x − value)²`` per case, in units of the mean square force
    error (e.g. ``{'g_am': (1.0, 0.1)}`` pulls the added-mass gain to theory).
    """

    label: str
    terms: Terms
    fit: Optional[Tuple[str, ...]] = None
    fixed: ExtendedConstants = field(default_factory=ExtendedConstants)
    theta_m_linear: Tuple[str, ...] = ()
    tied: Tuple[Tuple[str, str], ...] = ()
    prior: Dict[str, Tuple[float, float]] = field(default_factory=dict)

    def fitted(self) -> Tuple[str, ...]:
        """Names of the fitted base constants (followers of ``tied`` excluded)."""
        names = self.terms.constant_names()
        names = names if self.fit is None else tuple(n for n in self.fit if n in names)
        followers = {f for f, _ in self.tied}
        return tuple(n for n in names if n not in followers)

    def followers(self) -> Dict[str, str]:
        """``{follower: leader}`` of the tied constants the terms use and the fit estimates."""
        names = self.fitted()
        used = self.terms.constant_names()
        return {f: ld for f, ld in self.tied if ld in names and f in used}

    def parameters(self) -> Tuple[str, ...]:
        """Names of every fitted number (base constants, then θm slopes)."""
        base = self.fitted()
        return base + tuple(f'{n}_tm' for n in self.theta_m_linear if n in base)


@dataclass(frozen=True)
class FitOutcome:
    """Fitted numbers of a spec: ``values[name]`` for every name of ``spec.parameters()``.

    ``rms`` is the root of the case-averaged mean square of ΔF̂x and ΔF̂z
    (in-sample, with the fit's induced velocities).
    """

    spec: ModelSpec
    values: Dict[str, float]
    rms: float
    cases: Tuple[str, ...]

    def constants(self, kin: Kinematics) -> ExtendedConstants:
        """The constants for kinematics ``kin`` (θm-linear ones evaluated at its θm)."""
        out = {}
        for name in self.spec.fitted():
            v = self.values[name]
            if name in self.spec.theta_m_linear:
                v += self.values[f'{name}_tm'] * kin.theta_m
            out[name] = v
        for follower, leader in self.spec.followers().items():
            out[follower] = out[leader]
        return self.spec.fixed.with_values(list(out), list(out.values()))


def case_induced(case: ReferenceCase, terms: Terms) -> InducedVelocity:
    """Induced velocity of a case from its mean forces (zero when the term is off).

    Drag-dominated means beyond the momentum-theory branch
    (:class:`MomentumDomainError`) give zero, as no induced velocity exists.
    """
    if not terms.induced:
        return InducedVelocity(0.0, 0.0)
    try:
        return induced_velocity(*case.means, case.kin.h0)
    except MomentumDomainError:
        return InducedVelocity(0.0, 0.0)


def design(case: ReferenceCase, spec: ModelSpec) -> Tuple[np.ndarray, np.ndarray]:
    """Least-squares rows of one case: ``(A, b)`` with ``A x ≈ b`` in ``(F̂x, F̂z)`` stacked.

    Rows are scaled by ``1/√n`` so each case has the same weight; ``b`` is
    the reference minus the contribution of the fixed constants.
    """
    model = ExtendedModel(spec.fixed, spec.terms, case.pivot)
    _, basis = model.basis(case.kin, case_induced(case, spec.terms), case.n)
    names = spec.fitted()
    tied = spec.followers()
    col = {n: np.concatenate(basis[n]) for n in names}
    for follower, leader in tied.items():
        col[leader] = col[leader] + np.concatenate(basis[follower])
    cols = [col[n] for n in names]
    cols += [col[n] * case.kin.theta_m for n in spec.theta_m_linear if n in names]
    fixed = np.zeros(2 * case.n)
    for name, (bx, bz) in basis.items():
        if name not in names and name not in tied:
            fixed += getattr(spec.fixed, name) * np.concatenate((bx, bz))
    w = 1.0 / math.sqrt(case.n)
    a = np.column_stack(cols) if cols else np.zeros((2 * case.n, 0))
    return w * a, w * (np.concatenate((case.fx, case.fz)) - fixed)


def fit_constants(cases: Sequence[ReferenceCase], spec: ModelSpec) -> FitOutcome:
    """Fit the spec's global constants on ``cases`` by linear least squares (see module doc)."""
    if not cases:
        raise ValueError('cases = [] is invalid: allowed at least one reference case')
    rows = [design(c, spec) for c in cases]
    a = np.vstack([r[0] for r in rows])
    b = np.concatenate([r[1] for r in rows])
    names = spec.parameters()
    pa, pb = [], []
    for name, (value, weight) in spec.prior.items():
        if name in names and weight > 0.0:   # ridge row √w (x − x0) per case-weight unit
            row = np.zeros(len(names))
            row[names.index(name)] = math.sqrt(weight * len(cases))
            pa.append(row)
            pb.append(row[names.index(name)] * value)
    aa = np.vstack([a] + [np.array(pa)]) if pa else a
    bb = np.concatenate([b, np.array(pb)]) if pb else b
    x, *_ = np.linalg.lstsq(aa, bb, rcond=None)
    # rows carry 1/√n: Σ rows² / (2 N) is the case-averaged mean square of ΔF̂x, ΔF̂z
    rms = float(np.sqrt(np.sum((a @ x - b) ** 2) / (2 * len(cases))))
    return FitOutcome(spec, dict(zip(names, map(float, x))), rms,
                      tuple(c.name for c in cases))


# ---------------------------------------------------------------------------
# Prediction and statistics

@dataclass(frozen=True)
class CaseScore:
    """Statistics of one model on one case (|model − reference| of Ct, Cz and, if scored, C_m).

    ``cm`` and ``cm_model`` are None unless the model's moment and the
    case's were both given to :func:`score`.
    """

    ct: ErrorStats
    cz: ErrorStats
    ct_model: np.ndarray = field(repr=False)
    cz_model: np.ndarray = field(repr=False)
    note: str = ''
    cm: Optional[ErrorStats] = None
    cm_model: Optional[np.ndarray] = field(default=None, repr=False)


def score(case: ReferenceCase, t, ct, cz, note: str = '', cm=None) -> CaseScore:
    """Compare a model's Ct, Cz (and C_m = 2 M̂, if given) at times ``t`` with the case.

    Thesis statistics of ``|model − reference|``; the model is interpolated
    periodically onto the case's phases.  ``cm`` is scored when the case
    has a moment.
    """
    comp = compare_coefficients(t, ct, cz, case.t, case.ct, case.cz, period=case.kin.period)
    cm_stats = cm_on = None
    if cm is not None and case.m is not None:
        cm_on = interpolate_onto(t, cm, case.t, case.kin.period)
        cm_stats = error_stats(cm_on, case.cm)
    return CaseScore(comp.ct, comp.cz, comp.ct_model, comp.cz_model, note, cm_stats, cm_on)


def score_at_samples(case: ReferenceCase, t, ct, cz, cm=None) -> CaseScore:
    """:func:`score` at the model's own samples ``t`` [c/U∞].

    The reference's period (its phase average, dense) is interpolated
    periodically onto the samples, so a model given at a few samples a
    period is judged where it was computed, not between them.
    """
    per = case.kin.period
    ct, cz = np.asarray(ct, dtype=float), np.asarray(cz, dtype=float)
    cm_stats = None
    if cm is not None and case.m is not None:
        cm_stats = error_stats(np.asarray(cm, dtype=float),
                               interpolate_onto(case.t, case.cm, t, per))
    return CaseScore(error_stats(ct, interpolate_onto(case.t, case.ct, t, per)),
                     error_stats(cz, interpolate_onto(case.t, case.cz, t, per)), ct, cz, '',
                     cm_stats)


def predict_case(case: ReferenceCase, spec: ModelSpec, outcome: FitOutcome,
                 self_consistent: bool = True) -> ExtendedResult:
    """Extended-model forces for a case: self-consistent v_i, or from the case means.

    If the momentum-theory branch has no solution for the (iterated) mean
    forces (:class:`MomentumDomainError`, strong mean drag), the case is
    predicted without induced velocity and the result is marked
    ``converged = False``.
    """
    model = ExtendedModel(outcome.constants(case.kin), spec.terms, case.pivot)
    means = None if self_consistent else case.means
    try:
        return model.predict(case.kin, case.n, means)
    except MomentumDomainError:
        r = ExtendedModel(model.constants, _no_induced(spec.terms), case.pivot).predict(
            case.kin, case.n)
        return replace(r, converged=False, residual=math.inf)


def _note(r: ExtendedResult) -> str:
    if r.converged:
        return ''
    return 'v_i = 0 (no momentum solution)' if math.isinf(r.residual) else 'v_i not converged'


def _no_induced(terms: Terms) -> Terms:
    return replace(terms, induced=False)


def in_sample(cases: Sequence[ReferenceCase], spec: ModelSpec,
              self_consistent: bool = True) -> Tuple[FitOutcome, Dict[str, CaseScore]]:
    """Fit on all cases, score every case."""
    out = fit_constants(cases, spec)
    scores = {}
    for c in cases:
        r = predict_case(c, spec, out, self_consistent)
        scores[c.name] = score(c, r.t, r.ct, r.cz, _note(r))
    return out, scores


def leave_one_out(cases: Sequence[ReferenceCase], spec: ModelSpec,
                  self_consistent: bool = True
                  ) -> Tuple[Dict[str, FitOutcome], Dict[str, CaseScore]]:
    """Leave-one-case-out: fit on the other N−1 cases, predict the held-out one."""
    if len(cases) < 2:
        raise ValueError(f'{len(cases)} case(s) is invalid for leave-one-out: allowed >= 2')
    fits, scores = {}, {}
    for i, c in enumerate(cases):
        others = [o for j, o in enumerate(cases) if j != i]
        out = fit_constants(others, spec)
        r = predict_case(c, spec, out, self_consistent)
        fits[c.name] = out
        scores[c.name] = score(c, r.t, r.ct, r.cz, _note(r))
    return fits, scores


def npam_scores(case: ReferenceCase) -> Dict[str, CaseScore]:
    """NPAM Option 1/2 × E constant/parabolic, constants fitted on this case (chapter 3)."""
    hist = case.history if case.history is not None else case.one_period_history()
    try:
        a = analyse_case(case.name, hist)
    except (ValueError, np.linalg.LinAlgError):  # chapter-3 fit impossible on these data
        return {}
    out = {}
    for (option, e_model), m in a.models.items():
        label = f'NPAM Opt {option}, E {e_model}'
        if 'error' in m:
            continue
        r = m['result']
        out[label] = score(case, r.t, r.ct, r.cz, 'per-case constants')
    return out


def npam_table_scores(case: ReferenceCase) -> Dict[str, CaseScore]:
    """NPAM Option 2 with the thesis's constants of the nearest grid case (θm, φ).

    What the estimator's ``coefficients = table`` source does onboard: the
    only NPAM an off-grid case can have when its own chapter-3 fit is
    impossible (e.g. α_eff > 0 over the whole period, no Cl− to fit).
    """
    near = nearest_case(case.kin.theta_m, case.kin.phi)
    out = {}
    for e_model in ('constant', 'parabolic'):
        try:
            r = npam_predict(case.kin, near.coefficients, 2, e_model)
        except ValueError:          # ConvergenceError, or no momentum solution
            continue
        out[f'NPAM Opt 2, E {e_model}, thesis table ({near.name})'] = score(
            case, r.t, r.ct, r.cz, f'constants of case {near.name}')
    return out


def theodorsen_score(case: ReferenceCase) -> CaseScore:
    """Theodorsen–Garrick linear theory (no fitted constant)."""
    r = theodorsen_garrick(case.kin, case.t, case.pivot)
    return score(case, r.t, r.ct, r.cz, 'no constants')


RECOMMENDED = 'E*: wind, C(k), theory gains'
"""Label of the recommended variant (figures; docs/extended_model.md)."""


def recommended_spec() -> ModelSpec:
    """The recommended extended model E*: four global constants, theory gains.

    NPAM's wind axes and momentum core; circulation ``½ Û (cl_0 + cl_sin
    sin 2α)`` (one constant for both signs of α: no jump at α = 0) plus the
    Kramer circulation (gain 1), lagged by Theodorsen's C(k); drag
    ``cd0 + cd2 α²``; added mass at gain 1.  Fitted: ``cl_pos`` (= cl_neg
    = cl_0), ``cl_sin``, ``cd0``, ``cd2``; one of the :data:`CANDIDATES`
    (docs/extended_model.md).
    """
    return ModelSpec(RECOMMENDED, Terms(added_mass=True, rotational=True, wagner='theodorsen',
                                        sine_lift=True),
                     fit=('cl_pos', 'cl_neg', 'cl_sin', 'cd0', 'cd2'),
                     tied=(('cl_neg', 'cl_pos'),))


def default_specs() -> List[ModelSpec]:
    """The variants of the extended study's table (docs/extended_results.md).

    The quasi-steady core (global constants), each term added to it on its
    own, the recommended model, the recommended model with each term
    removed (ablation), and richer variants (all terms with fitted gains,
    chord-normal, Polhamus LEV, Cl±(θm)).
    """
    theory = ('cl_pos', 'cl_neg', 'cd0', 'cd2', 'cl_sin', 'cl_lev')
    every = dict(added_mass=True, rotational=True, wagner='theodorsen', sine_lift=True,
                 lev=True)
    star = recommended_spec()
    out = [
        ModelSpec('E: quasi-steady (wind)', Terms()),
        ModelSpec('E: + added mass (theory)', Terms(added_mass=True), fit=theory),
        ModelSpec('E: + added mass (fitted gain)', Terms(added_mass=True)),
        ModelSpec('E: + rotational (fitted gain)', Terms(rotational=True)),
        ModelSpec('E: + Wagner (C(k))', Terms(wagner='theodorsen')),
        ModelSpec('E: + chord-normal', Terms(formulation='chord')),
        ModelSpec('E: + sin 2α lift', Terms(sine_lift=True)),
        ModelSpec('E: + LEV (Polhamus)', Terms(lev=True)),
        star,
    ]
    for label, change in (('added mass', dict(added_mass=False)),
                          ('rotational', dict(rotational=False)),
                          ('Wagner', dict(wagner='none')),
                          ('sin 2α', dict(sine_lift=False))):
        out.append(replace(star, label=f'E* − {label}', terms=replace(star.terms, **change)))
    odd = ExtendedConstants(cl_pos=0.0, cl_neg=0.0)
    out += [
        replace(star, label='E* with Cl± (jump at α = 0)', tied=()),
        replace(star, label='E*, cl_0 = c0 + c1 θm', theta_m_linear=('cl_pos',)),
        replace(star, label='E*, Jones lag (onboard form)',
                terms=replace(star.terms, wagner='jones')),
        replace(star, label='E*, lag on travelled distance',
                terms=replace(star.terms, wagner='travel')),
        replace(star, label='E* odd law: sin 2α + LEV, no cl_0',
                terms=replace(star.terms, lev=True), fit=('cl_sin', 'cl_lev', 'cd0', 'cd2'),
                fixed=odd, tied=()),
        replace(star, label='E*, theory lift (cl_sin = π, cl_0 = 0)', fit=('cd0', 'cd2'),
                fixed=ExtendedConstants(cl_pos=0.0, cl_neg=0.0, cl_sin=math.pi), tied=()),
    ]
    # the theory-lift model with one theory value freed at a time: do the data agree?
    theory = out[-1]
    out += [replace(theory, label=f'E*, theory lift, {name} fitted (theory {value})',
                    fit=('cd0', 'cd2', key))
            for name, key, value in (('lift slope cl_sin', 'cl_sin', 'π'),
                                     ('Kramer gain g_rot', 'g_rot', '1'),
                                     ('added-mass gain g_am', 'g_am', '1'))]
    out += [
        replace(star, label='E*, chord-normal', terms=replace(star.terms, formulation='chord')),
        ModelSpec('E: all, wind, fitted gains', Terms(**every)),
        ModelSpec('E: all, chord, fitted gains', Terms(formulation='chord', **every)),
        ModelSpec('E: all, chord, Cl±(θm)', Terms(formulation='chord', **every),
                  theta_m_linear=('cl_pos', 'cl_neg')),
    ]
    return out


@dataclass
class Comparison:
    """Per-case scores of every model: ``scores[label][case]``, and the fitted numbers."""

    cases: List[str]
    scores: Dict[str, Dict[str, CaseScore]] = field(default_factory=dict)
    fits: Dict[str, FitOutcome] = field(default_factory=dict)

    def mean(self, label: str, attr: str = 'eps_avg') -> Tuple[float, float, int]:
        """Mean over the scored cases of Ct and Cz statistic ``attr``, and the count."""
        s = self.scores[label].values()
        ct = [getattr(v.ct, attr) for v in s]
        cz = [getattr(v.cz, attr) for v in s]
        return (float(np.mean(ct)) if ct else math.nan, float(np.mean(cz)) if cz else math.nan,
                len(ct))


def compare(cases: Sequence[ReferenceCase], specs: Optional[Sequence[ModelSpec]] = None,
            loco: Optional[bool] = None) -> Comparison:
    """Score NPAM, Theodorsen–Garrick and every spec (in-sample and, with ≥ 2 cases, LOCO)."""
    specs = list(default_specs() if specs is None else specs)
    loco = len(cases) >= 2 if loco is None else loco
    comp = Comparison([c.name for c in cases])
    for c in cases:
        for label, s in npam_scores(c).items():
            comp.scores.setdefault(label, {})[c.name] = s
        comp.scores.setdefault('Theodorsen–Garrick', {})[c.name] = theodorsen_score(c)
    for spec in specs:
        fit, sc = in_sample(cases, spec)
        comp.scores[f'{spec.label} [in-sample]'] = sc
        comp.fits[spec.label] = fit
        if loco:
            comp.scores[f'{spec.label} [LOCO]'] = leave_one_out(cases, spec)[1]
    return comp


OFF_GRID_SPECS = ('E: quasi-steady (wind)', 'E*, chord-normal', 'E: all, wind, fitted gains')
"""Variants scored off the grid besides the candidates (:data:`CANDIDATES`)."""

GRID_TAG = '[fitted on the grid]'


def off_grid(train: Sequence[ReferenceCase], cases: Sequence[ReferenceCase],
             specs: Optional[Sequence[ModelSpec]] = None) -> Comparison:
    """Score models fitted on the grid (``train``) on kinematics off it (``cases``).

    Every extended variant is fitted once on all of ``train`` and predicts each
    off-grid case from its kinematics alone (self-consistent v_i); NPAM runs
    with its own chapter-3 constants where they can be fitted (in-sample) and
    with the thesis's table of the nearest grid case (as onboard);
    Theodorsen–Garrick has no constant.
    """
    if not train:
        raise ValueError('train = [] is invalid: allowed at least one grid case')
    if specs is None:
        specs = [spec_by_label(label) for label in CANDIDATES + OFF_GRID_SPECS]
    comp = Comparison([c.name for c in cases])
    for c in cases:
        own = {f'{label}, own constants (in-sample)': sc
               for label, sc in npam_scores(c).items() if label.startswith('NPAM Opt 2')}
        for label, sc in list(own.items()) + list(npam_table_scores(c).items()):
            comp.scores.setdefault(label, {})[c.name] = sc
        comp.scores.setdefault('Theodorsen–Garrick', {})[c.name] = theodorsen_score(c)
    for spec in specs:
        fit = fit_constants(train, spec)
        comp.fits[spec.label] = fit
        per = comp.scores.setdefault(f'{spec.label} {GRID_TAG}', {})
        for c in cases:
            r = predict_case(c, spec, fit)
            per[c.name] = score(c, r.t, r.ct, r.cz, _note(r))
    return comp


def off_grid_table(comp: Comparison) -> List[str]:
    """ε_avg of Ct / Cz per off-grid case and their mean (cases a model cannot run: —)."""
    lines = ['| model | ' + ' | '.join(f'{c} Ct | {c} Cz' for c in comp.cases)
             + ' | mean Ct | mean Cz |', '|---|' + '---|' * (2 * len(comp.cases) + 2)]
    for label, per in comp.scores.items():
        cells = []
        for c in comp.cases:
            s = per.get(c)
            cells += ['—', '—'] if s is None else [f'{s.ct.eps_avg:.3f}', f'{s.cz.eps_avg:.3f}']
        if len(per) == len(comp.cases):
            ct, cz, _ = comp.mean(label)
            cells += [f'{ct:.3f}', f'{cz:.3f}']
        else:
            cells += ['—', '—']
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    return lines


# ---------------------------------------------------------------------------
# Report: tables and figures

def markdown_tables(comp: Comparison) -> List[str]:
    """Mean table, then one table per case (ε_avg, ε_max, σ of Ct and Cz)."""
    head = ('| model | Ct ε_avg | Ct ε_max | Ct σ | Cz ε_avg | Cz ε_max | Cz σ |',
            '|---|---|---|---|---|---|---|')
    lines = [f'### Mean over {len(comp.cases)} case(s): {", ".join(comp.cases)}', '', *head]
    for label, per in comp.scores.items():
        if not per:
            continue
        cells = []
        for attr in ('eps_avg', 'eps_max', 'sigma'):
            cells.append(comp.mean(label, attr))
        lines.append(f'| {label} | {cells[0][0]:.3f} | {cells[1][0]:.3f} | {cells[2][0]:.3f} | '
                     f'{cells[0][1]:.3f} | {cells[1][1]:.3f} | {cells[2][1]:.3f} |')
    for case in comp.cases:
        lines += ['', f'### Case {case}', '', *head]
        for label, per in comp.scores.items():
            s = per.get(case)
            if s is None:
                continue
            mark = f' ({s.note})' if s.note.startswith('v_i') else ''
            lines.append(f'| {label}{mark} | {s.ct.eps_avg:.3f} | {s.ct.eps_max:.3f} | '
                         f'{s.ct.sigma:.3f} | {s.cz.eps_avg:.3f} | {s.cz.eps_max:.3f} | '
                         f'{s.cz.sigma:.3f} |')
    lines += ['', '### Fitted constants (in-sample, all cases)', '',
              '| model | constants | rms of ΔF̂ |', '|---|---|---|']
    for label, fit in comp.fits.items():
        vals = ', '.join(f'{k} = {v:+.4f}' for k, v in fit.values.items())
        lines.append(f'| {label} | {vals} | {fit.rms:.4f} |')
    return lines


def plot_case(case: ReferenceCase, comp: Comparison, labels: Sequence[str], path) -> str:
    """Ct and Cz over a period: reference (DNS) against the models ``labels``."""
    series = {'DNS (OpenFOAM)': (case.t, case.ct, case.cz)}
    for label in labels:
        s = comp.scores.get(label, {}).get(case.name)
        if s is not None:
            series[label] = (case.t, s.ct_model, s.cz_model)
    t = case.t
    return plot_ct_cz(t, case.kin.period, series, h_hat=case.kin.plunge(t), path=path,
                      title=f'Case {case.name}: DNS vs NPAM vs extended',
                      reference_label='DNS (OpenFOAM)')


def plot_contributions(case: ReferenceCase, result: ExtendedResult, path,
                       title: Optional[str] = None) -> str:
    """Ct and Cz of each term of an extended-model result, their sum and the reference."""
    ph = result.t / case.kin.period
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.4), sharex=True)
    for ax, sign, idx, ref, tot, name in ((axes[0], -2.0, 0, case.ct, result.ct, 'C_t'),
                                          (axes[1], 2.0, 1, case.cz, result.cz, 'C_z')):
        ax.plot(case.t / case.kin.period, ref, 'k', lw=2.0, label='DNS')
        ax.plot(ph, tot, 'C3', lw=1.6, label='extended (sum)')
        for j, (term, pair) in enumerate(result.contributions.items()):
            ax.plot(ph, sign * pair[idx], lw=1.0, ls='--', color=f'C{j}', label=term)
        ax.set_ylabel(f'${name}$')
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color='0.6', lw=0.6)
    axes[1].set_xlabel('$t/T$')
    axes[1].set_xlim(0.0, 1.0)
    axes[0].legend(fontsize='small', ncol=2)
    return save_figure(fig, path, 120, title or f'Case {case.name}: contribution of each term')


CANDIDATES = (RECOMMENDED, 'E*, theory lift (cl_sin = π, cl_0 = 0)',
              'E* odd law: sin 2α + LEV, no cl_0')
"""Variants eligible to ship (few global constants, onboard-capable), chosen before the
18-case run; :func:`select` picks one of them by leave-one-case-out score."""
GOALS = (0.30, 0.70)
"""The goals for the 18-case mean ε_avg of Ct and Cz (leave-one-case-out)."""


def selection_score(comp: 'Comparison', label: str) -> float:
    """``mean LOCO ε_avg(Ct)/0.30 + mean LOCO ε_avg(Cz)/0.70`` (lower is better).

    Each coefficient is measured against its goal, so neither dominates by scale.
    Falls back to the in-sample scores when there is no LOCO (one case).
    """
    key = f'{label} [LOCO]' if f'{label} [LOCO]' in comp.scores else f'{label} [in-sample]'
    ct, cz, n = comp.mean(key)
    return ct / GOALS[0] + cz / GOALS[1] if n else math.inf


def select(comp: 'Comparison', candidates: Sequence[str] = CANDIDATES) -> str:
    """The candidate with the lowest :func:`selection_score` (ties: the first listed)."""
    scored = [(selection_score(comp, c), i, c) for i, c in enumerate(candidates)
              if f'{c} [in-sample]' in comp.scores]
    if not scored:
        raise ValueError(f'candidates = {list(candidates)} is invalid: allowed labels of '
                         'the compared specs')
    return min(scored)[2]


def spec_by_label(label: str, specs: Optional[Sequence[ModelSpec]] = None) -> ModelSpec:
    """The spec called ``label`` among ``specs`` (default: :func:`default_specs`)."""
    for s in specs or default_specs():
        if s.label == label:
            return s
    raise ValueError(f'spec label = {label!r} is invalid: allowed one of the default specs')


def write_report(cases: Sequence[ReferenceCase], out_md, img_dir,
                 specs: Optional[Sequence[ModelSpec]] = None,
                 best: Optional[str] = None,
                 offgrid: Sequence[ReferenceCase] = ()) -> Comparison:
    """Run :func:`compare`, write the Markdown tables and the figures.

    ``best`` (the variant drawn in the figures) defaults to :func:`select`'s choice.
    ``offgrid`` cases (kinematics off the 18-case grid) get their own section:
    :func:`off_grid` with the candidates fitted on ``cases``.
    """
    comp = compare(cases, specs)
    if best is None:
        try:
            best = select(comp)
        except ValueError:
            best = RECOMMENDED
    out_md, img_dir = Path(out_md), Path(img_dir)
    img_dir.mkdir(parents=True, exist_ok=True)
    lines = ['# Extended model against the reference data', '',
             'Generated by `npam study extended`. NPAM rows: constants fitted '
             'per case (in-sample by construction). E rows: global constants, '
             'self-consistent induced velocity; [LOCO] = fitted without the case.', '']
    lines += ['## Selection', '',
              f'Shipped variant (lowest LOCO ε_avg(Ct)/{GOALS[0]} + ε_avg(Cz)/{GOALS[1]} among '
              'the candidates fixed before the 18-case run): **' + best + '**.', '',
              '| candidate | score | mean LOCO Ct ε_avg | mean LOCO Cz ε_avg |',
              '|---|---|---|---|']
    for cand in CANDIDATES:
        if f'{cand} [LOCO]' in comp.scores:
            ct, cz, _ = comp.mean(f'{cand} [LOCO]')
            lines.append(f'| {cand} | {selection_score(comp, cand):.3f} | {ct:.3f} | {cz:.3f} |')
    lines += ['']
    off = off_grid(cases, offgrid) if offgrid else None
    if off is not None:
        lines += ['## Off-grid validation', '',
                  'Kinematics off the 18-case grid (OpenFOAM, same mesh and Δt; '
                  'docs/cfd.md): every extended variant fitted on all grid cases, NPAM '
                  'Option 2 with its own constants where they can be fitted and with the '
                  "thesis's table of the nearest grid case (as onboard). ε_avg:", '']
        for c in offgrid:
            kin = c.kin
            lines.append(f'* {c.name}: k = {kin.k:g}, h0/c = {kin.h0:g}, '
                         f'θm = {math.degrees(kin.theta_m):g}°, '
                         f'θ0 = {math.degrees(kin.theta0):g}°, φ = {math.degrees(kin.phi):g}°')
        lines += ['', *off_grid_table(off), '']
    lines += markdown_tables(comp)
    lines += ['', '## Figures', '']
    tag = '[LOCO]' if len(cases) >= 2 else '[in-sample]'
    by_label = {s.label: s for s in (specs or default_specs())}
    if best not in by_label:              # figures of the last variant given
        best = list(by_label)[-1]
    spec = by_label[best]
    for c in cases:
        p = plot_case(c, comp, ['NPAM Opt 2, E constant', 'Theodorsen–Garrick',
                                f'{best} {tag}'], img_dir / f'extended_{c.name}.png')
        lines.append(f'![{c.name}]({os.path.relpath(p, out_md.parent)})')
        r = predict_case(c, spec, comp.fits[best])
        p = plot_contributions(c, r, img_dir / f'contributions_{c.name}.png',
                               f'Case {c.name}: terms of "{best}" (in-sample constants)')
        lines.append(f'![{c.name} terms]({os.path.relpath(p, out_md.parent)})')
    if off is not None:
        near = [label for label in off.scores if 'thesis table' in label and 'constant' in label]
        for c in offgrid:
            p = plot_case(c, off, near[:1] + ['Theodorsen–Garrick', f'{best} {GRID_TAG}'],
                          img_dir / f'offgrid_{c.name}.png')
            lines.append(f'![{c.name}]({os.path.relpath(p, out_md.parent)})')
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_md.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return comp


def write_constants(cases: Sequence[ReferenceCase], path: Optional[str] = None,
                    spec: Optional[ModelSpec] = None) -> str:
    """Fit ``spec`` (default: the recommended one) on ``cases`` and write the model file.

    The file is what the estimator's ``model = extended`` loads
    (:mod:`npam_ros.models.constants`); constants may not depend on θm here.
    """
    spec = spec or recommended_spec()
    if spec.theta_m_linear:
        raise ValueError(f'spec {spec.label!r}: theta_m_linear = {spec.theta_m_linear} is '
                         'invalid for the estimator file: allowed () (global constants)')
    fit = fit_constants(cases, spec)
    pivots = {c.pivot for c in cases}
    if len(pivots) != 1:
        raise ValueError(f'pivots = {sorted(pivots)} is invalid: allowed one pitch axis')
    model = ExtendedModel(fit.constants(cases[0].kin), spec.terms, pivots.pop())
    levels = sorted({m.group(1) for c in cases if c.history is not None
                     for m in [re.search(r'mesh (L\d+)', (c.history.metadata or {})
                                         .get('source', ''))] if m})
    prov = {'generated_by': 'npam study extended --write-constants',
            'reference': 'npam_ros OpenFOAM runs (docs/cfd.md), mesh level(s) '
                         + ', '.join(levels),
            'fit_rms_force': fit.rms, 'fitted': list(fit.values),
            'note': 'fitted on every case listed; docs/extended_results.md gives the '
                    'leave-one-case-out scores of the same spec'}
    return save_extended(path or DEFAULT_PATH, spec.label, model, fit.cases, prov)
