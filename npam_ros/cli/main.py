"""The ``npam`` command: predict, fit and compare from the shell.

Sub-commands (``npam <cmd> --help`` for all options):

* ``npam predict --case 1003 --option 2 --e-model constant`` — run NPAM on
  a thesis case (or explicit kinematics/coefficients); prints a table, and
  with ``--plot out.png`` draws Ct and Cz over a period (thesis figs.
  4.1–4.12), with ``--reference REF`` against a reference force history.
* ``npam fit FORCES`` — chapter-3 constants and statistics of a force
  history (docs/force_history_format.md).
* ``npam compare --reference REF`` — ε_avg, ε_max, σ of Ct and Cz (and of
  C_m and C_P where model and reference both have a moment, with the mean
  power and efficiency of both) of a model (NPAM run with our
  centre-of-pressure moment, ``--model`` force history, or ``--bag``
  recording) against a reference, overall and per stroke; folded onto one period for a periodic
  reference, sample by sample in time after the first period for a maneuver
  (the onboard estimator run offline on its states by default).
* ``npam bag recover BAG`` — make a recording cut short (SIGKILL, power
  loss) readable by every reader again.

``predict``, ``fit``, ``compare``, ``demo``, ``replay-test``, ``report`` and
``bag recover`` take ``--json`` for machine-readable output.  Bad input
prints one line ``npam …: error: …`` and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np

from npam_ros.analysis.comparison import compare_in_time, compare_periods, compare_series, \
    during_over_after, change_window, is_periodic, one_period, reference_kind, \
    reference_label, reference_motion
from npam_ros.analysis.fitting import fit_all
from npam_ros.analysis.plotting import plot_ct_cz, plot_forces_periods
from npam_ros.analysis.dns_report import default_reference_dir, write_report
from npam_ros.cli import bag as bag_cmd, study
from npam_ros.cli.common import CliError, stats_rows, stroke_rows, table, threshold, \
    threshold_failures
from npam_ros.cli.replay import cmd_demo, cmd_replay_test
from npam_ros.core.conventions import moment_coefficient, thrust_coefficient, \
    vertical_coefficient
from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import motion_dict
from npam_ros.io.bag_forces import bag_provenance, check_bag_period, \
    kinematics_from_provenance, model_from_bag, reference_from_bag, time_origin_ns
from npam_ros.io.force_history import (check_reference, ForceHistory, last_periods,
                                       read_force_history, whole_periods,
                                       write_force_history)
from npam_ros.models import cases
from npam_ros.models.coefficients import Coefficients
from npam_ros.models.constants import DEFAULT_VORTEX, load_extended, load_vortex, \
    load_vortex_moment, load_vortex_pitch_gain
from npam_ros.models.moment import npam_cop_of, npam_moment
from npam_ros.models.npam import DEFAULT_SAMPLES, NpamResult, predict
from npam_ros.models.results import PeriodForces
from npam_ros.models.vortex import periodic_wrench
from npam_ros.estimator.parameters import params_yaml
from npam_ros.ros import dds_profile

DEFAULT_CASE = '1003'
KIN_FLAGS = ('k', 'h0', 'theta_m_deg', 'theta0_deg', 'phi_deg', 'beta_deg')
COEFF_FLAGS = ('cl_pos', 'cl_neg', 'k1', 'k2', 'cd_pos', 'cd_neg')
MOMENT_PIVOT = 0.25
"""Pitch axis x_p/c the models' moments are taken about: our OpenFOAM runs' (c/4)."""


# ---------------------------------------------------------------------------
# argument helpers

def _add_model_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group('model', 'a thesis case, optionally overridden field by field')
    g.add_argument('--case', default=None,
                   help=f'thesis case {cases.CASE_NAMES[0]}…{cases.CASE_NAMES[-1]} '
                        f'(default {DEFAULT_CASE}, or the reference file\'s case)')
    g.add_argument('--option', type=int, choices=(1, 2), default=2,
                   help='NPAM option: 1 = mean forces in, 2 = iterate (default 2)')
    g.add_argument('--e-model', choices=('constant', 'parabolic'), default='constant',
                   help='efficiency model (default constant)')
    g.add_argument('--mean-fx', type=float, help='Option 1 input mean Fx_hat')
    g.add_argument('--mean-fz', type=float, help='Option 1 input mean Fz_hat')
    g.add_argument('--samples', type=int, default=DEFAULT_SAMPLES,
                   help='samples per period (default 2000)')
    g.add_argument('--tol', type=float, default=1e-8, help='Option 2 tolerance')
    k = p.add_argument_group('explicit kinematics (override the case)')
    k.add_argument('--k', type=float, help='reduced frequency k = 2 pi f c / U')
    k.add_argument('--h0', type=float, help='plunge amplitude h0/c')
    k.add_argument('--theta-m-deg', type=float, help='mean pitch [deg]')
    k.add_argument('--theta0-deg', type=float, help='pitch amplitude [deg]')
    k.add_argument('--phi-deg', type=float, help='pitch phase ahead of plunge [deg]')
    k.add_argument('--beta-deg', type=float, help='stroke-plane tilt [deg]')
    c = p.add_argument_group('explicit coefficients (override the case)')
    c.add_argument('--cl-pos', type=float, help='Cl for alpha_eff > 0 (table 3.5)')
    c.add_argument('--cl-neg', type=float, help='Cl for alpha_eff < 0 (table 3.5)')
    c.add_argument('--k1', type=float, help='Cd = K1 + K2 alpha^2: K1 (table 3.3)')
    c.add_argument('--k2', type=float, help='Cd = K1 + K2 alpha^2: K2 [1/rad^2]')
    c.add_argument('--cd-pos', type=float, help='mean Cd for alpha_eff > 0 (table 3.11)')
    c.add_argument('--cd-neg', type=float, help='mean Cd for alpha_eff < 0 (table 3.11)')


def _add_output_args(p: argparse.ArgumentParser) -> None:
    p.add_argument('--json', action='store_true', help='print JSON instead of a table')
    p.add_argument('--plot', metavar='PNG', help='write a figure to this PNG file')


def model_from_args(args, reference: Optional[ForceHistory] = None
                    ) -> Tuple[str, Kinematics, Coefficients]:
    """Resolve case, kinematics and coefficients from the flags (flags override).

    The name is the thesis case's, or says which flags replaced its values
    (:func:`input_label`).
    """
    name = args.case
    if name is None and reference is not None:
        name = reference.metadata.get('case')
    name = name or DEFAULT_CASE
    case = cases.thesis_case(name)
    base = case.kinematics
    if reference is not None and reference.kinematics is not None and args.case is None:
        base = reference.kinematics
    kin_vals = {'k': base.k, 'h0': base.h0, 'theta_m_deg': math.degrees(base.theta_m),
                'theta0_deg': math.degrees(base.theta0), 'phi_deg': math.degrees(base.phi),
                'beta_deg': math.degrees(base.beta)}
    kin_vals.update({f: getattr(args, f) for f in KIN_FLAGS if getattr(args, f) is not None})
    kin = Kinematics.from_degrees(**kin_vals)
    coeff_vals = {f: getattr(case.coefficients, f) for f in COEFF_FLAGS}
    coeff_vals.update({f: getattr(args, f) for f in COEFF_FLAGS
                       if getattr(args, f) is not None})
    return input_label(args, name), kin, Coefficients(**coeff_vals)


def input_label(args, case: str) -> str:
    """``1003``, or what explicit flags replaced: ``explicit kinematics (constants of 1003)``."""
    kin = any(getattr(args, f, None) is not None for f in KIN_FLAGS)
    coeff = any(getattr(args, f, None) is not None for f in COEFF_FLAGS)
    if kin and coeff:
        return f'explicit kinematics and constants (others of case {case})'
    if kin:
        return f'explicit kinematics (constants of case {case})'
    if coeff:
        return f'case {case} kinematics, explicit constants'
    return case


def case_of(label: str) -> str:
    """The thesis case a :func:`input_label` names (its last 4-digit word)."""
    names = [w.strip('()') for w in label.split() if w.strip('()') in cases.CASE_NAMES]
    return names[-1] if names else label


def _reference_means(ref: ForceHistory, kin: Kinematics) -> Tuple[float, float, str]:
    """Mean forces of the reference over its last (up to 5) periods (section 3.2.1)."""
    one = one_period(ref, kin)
    n = one.metadata.get('phase_averaged_periods')
    what = f'reference, mean of last {n} period(s)' if n else 'reference, all samples'
    return float(np.mean(one.fx_hat)), float(np.mean(one.fz_hat)), what


def run_model(args, kin: Kinematics, coeffs: Coefficients, name: str,
              reference: Optional[ForceHistory]) -> Tuple[NpamResult, str]:
    """Run NPAM; for Option 1 pick the input mean forces and say where they came from."""
    source = ''
    means = None
    if args.mean_fx is not None or args.mean_fz is not None:
        if args.mean_fx is None or args.mean_fz is None:
            raise CliError('--mean-fx and --mean-fz go together: give both or neither')
        means, source = (args.mean_fx, args.mean_fz), 'command line'
    elif args.option == 1:
        ref = reference if reference is not None else (
            _bundled(name) if name in cases.CASE_NAMES else None)
        if ref is not None:
            mfx, mfz, source = _reference_means(ref, kin)
            means = (mfx, mfz)
        else:
            r2 = predict(kin, coeffs, 2, args.e_model, None, args.samples, args.tol)
            means = (r2.mean_fx, r2.mean_fz)
            source = 'Option 2 fixed point (no reference data for these kinematics)'
    result = predict(kin, coeffs, args.option, args.e_model, means, args.samples, args.tol)
    return result, source


def _bundled(name: str) -> Optional[ForceHistory]:
    path = cases.reference_path(name)
    return read_force_history(path) if path is not None else None


def npam_moment_of(r: NpamResult, name: str) -> Tuple[np.ndarray, str]:
    """NPAM's pitching moment ``M̂`` about c/4 (nose up > 0) over its period, and its label.

    Our centre-of-pressure extension, not the thesis's (whose NPAM has no
    moment): the chord-normal NPAM force at ``x_cp±`` of the case
    (:func:`npam_ros.models.moment.npam_moment`, the shipped per-case table;
    off the grid the nearest grid case's, :func:`npam_ros.models.moment.npam_cop_of`).
    """
    kin = r.kinematics
    cop = npam_cop_of(case_of(name), kin)
    m = npam_moment(r.fx, r.fz, kin.pitch(r.t), r.alpha, cop, MOMENT_PIVOT)
    return m, (f'NPAM + centre of pressure x_cp+ {cop.xcp_pos:.3f}, x_cp- {cop.xcp_neg:.3f} '
               f'of case {cop.case} (npam_ros extension, not the thesis\'s: its NPAM has no '
               'moment)')


def _load_reference(path: Optional[str]) -> Optional[ForceHistory]:
    if path is None:
        return None
    p = Path(path)
    if p.suffix == '.mcap' or p.is_dir():
        return reference_from_bag(p)
    return _read_history('--reference', path, 'a force-history CSV or a bag (.mcap, or its '
                                              'directory)')


def _read_history(flag: str, path: str, allowed: str = 'a force-history CSV, '
                  'docs/force_history_format.md') -> ForceHistory:
    """The force history ``flag`` names; CliError (one line) when there is no such file."""
    if not Path(path).is_file():
        raise CliError(f'{flag} {path}: no such file (allowed {allowed})')
    return read_force_history(path)


# ---------------------------------------------------------------------------
# output helpers

def _deg(rad: float) -> float:
    return round(math.degrees(rad), 10)


def _result_dict(name, r: NpamResult, source: str) -> dict:
    kin = r.kinematics
    d = {
        'case': name, 'model': f'NPAM Option {r.option}, E model {r.e_model}',
        'option': r.option, 'e_model': r.e_model,
        'kinematics': {'k': kin.k, 'h0': kin.h0, 'theta_m_deg': _deg(kin.theta_m),
                       'theta0_deg': _deg(kin.theta0),
                       'phi_deg': _deg(kin.phi), 'beta_deg': _deg(kin.beta)},
        'converged': r.converged, 'iterations': r.iterations,
        'mean_fx_in': r.mean_fx_in, 'mean_fz_in': r.mean_fz_in,
        'mean_fx': r.mean_fx, 'mean_fz': r.mean_fz,
        'mean_ct': thrust_coefficient(r.mean_fx), 'mean_cz': vertical_coefficient(r.mean_fz),
        'u_i': r.induced.u, 'w_i': r.induced.w, 'cl0': r.cl0,
        'mean_force_source': source or None,
        'samples': int(r.t.size),
    }
    if r.option == 1:   # eq. 2.43 fits C_L0 on the x mean alone: say what the z mean does
        d['option1_matches'] = {'mean_fx': 'exactly (C_L0 from eq. 2.43)',
                                'mean_fz_out_minus_in': r.mean_fz - r.mean_fz_in}
    return d


def _result_rows(d: dict) -> List[Tuple[str, str]]:
    k = d['kinematics']
    rows = [('case', f"{d['case']}  (k {k['k']:.4g}, h0/c {k['h0']:.4g}, theta_m "
                     f"{k['theta_m_deg']:.4g} deg, theta0 {k['theta0_deg']:.4g} deg, "
                     f"phi {k['phi_deg']:.4g} deg)"),
            ('model', d['model'])]
    if d.get('converged') is not None:
        rows.append(('converged', f"{d['converged']} in {d['iterations']} iteration(s)"))
    rows += [('mean Fx_hat, Fz_hat', f"{d['mean_fx']:+.6f}  {d['mean_fz']:+.6f}"),
             ('mean Ct, Cz', f"{d['mean_ct']:+.6f}  {d['mean_cz']:+.6f}")]
    if d.get('u_i') is not None:
        rows.append(('induced u_i, w_i', f"{d['u_i']:+.6f}  {d['w_i']:+.6f}  (units of U_inf)"))
    if d.get('cl0') is not None:
        rows.append(('C_L0 (eq. 2.43)', f"{d['cl0']:.6f}"))
    if d.get('mean_force_source'):
        rows.append(('input mean forces', f"{d['mean_fx_in']:+.6f}  {d['mean_fz_in']:+.6f}  "
                                          f"({d['mean_force_source']})"))
    if d.get('option1_matches'):
        miss = d['option1_matches']['mean_fz_out_minus_in']
        rows.append(('Option 1 matches', f"the input mean Fx_hat exactly (C_L0 is fitted on it, "
                                         f"eq. 2.43), not Fz_hat: output {d['mean_fz']:+.6f} "
                                         f"vs input {d['mean_fz_in']:+.6f}, off by {miss:+.6f}"))
    return rows


def _plot(path, title, kin, series, reference_label=None):
    t = kin.period_samples(DEFAULT_SAMPLES)
    return plot_ct_cz(t, kin.period, series, h_hat=kin.plunge(t), path=path, title=title,
                      reference_label=reference_label)


def _reference_label(ref: ForceHistory, kin: Kinematics, path: str) -> Tuple[ForceHistory, str]:
    """The reference's one period and its plot label (what it is, the file, the averaging)."""
    r1 = one_period(ref, kin)
    return r1, reference_label(r1, Path(path).name)


# ---------------------------------------------------------------------------
# sub-commands

def _extended_prediction(args, kin: Kinematics, means) -> Tuple[object, dict, str]:
    """The shipped (or ``--extended-file``) extended model at ``kin``; Option 1: v_i from means."""
    ext = load_extended(args.extended_file)
    r = ext.model.predict(kin, args.samples, means if args.option == 1 else None)
    d = {'model': f'extended ({ext.label})', 'extended_file': ext.path,
         'fitted_on': list(ext.fitted_on), 'converged': r.converged,
         'iterations': r.iterations, 'ext_mean_fx': r.mean_fx, 'ext_mean_fz': r.mean_fz,
         'ext_mean_ct': thrust_coefficient(r.mean_fx),
         'ext_mean_cz': vertical_coefficient(r.mean_fz),
         'ext_u_i': r.induced.u, 'ext_w_i': r.induced.w,
         'mean_fx': r.mean_fx, 'mean_fz': r.mean_fz,
         'mean_ct': thrust_coefficient(r.mean_fx), 'mean_cz': vertical_coefficient(r.mean_fz),
         'u_i': r.induced.u, 'w_i': r.induced.w, 'cl0': None}
    c = ext.model.constants
    d['moment_model'] = (f'extended model moment law: x_cp = {c.xcp0:.3f} + {c.xcp_sep:.3f} '
                         f'f(alpha), non-circulatory gain {c.g_am_moment:g} '
                         '(docs/extended_model.md)')
    return r, d, f'extended model ({ext.label})'


def _vortex_prediction(args, kin: Kinematics) -> Tuple[object, dict, str, np.ndarray]:
    """The vortex model (shipped or ``--vortex-file`` parameters) at ``kin``, pivot c/4.

    Returns its period, the summary, the label and its moment ``M̂``: the
    file's moment law on its force, else its angular-impulse moment
    (:func:`npam_ros.models.vortex.periodic_wrench`).
    """
    params = load_vortex(args.vortex_file)
    law = load_vortex_moment(args.vortex_file)
    gain = load_vortex_pitch_gain(args.vortex_file)
    t, fx, fz, m = periodic_wrench(kin, params, MOMENT_PIVOT, law, gain)
    r = PeriodForces(t, fx, fz)
    mfx, mfz = float(r.fx.mean()), float(r.fz.mean())
    d = {'model': 'vortex (LDVM)', 'vortex_file': str(args.vortex_file or DEFAULT_VORTEX),
         'lesp_crit': params.lesp_crit, 'friction': params.friction,
         'reynolds': params.reynolds, 'pitch_added_mass_gain': gain,
         'vortex_mean_ct': float(r.ct.mean()),
         'vortex_mean_cz': float(r.cz.mean()), 'mean_fx': mfx, 'mean_fz': mfz,
         'mean_ct': thrust_coefficient(mfx), 'mean_cz': vertical_coefficient(mfz),
         'converged': None, 'iterations': None, 'u_i': None, 'w_i': None, 'cl0': None,
         'mean_force_source': None,
         'moment_model': ('vortex model: its angular-impulse moment' if law is None else
                          f'vortex model force + moment law x_cp = {law.xcp0:.3f} + '
                          f'{law.xcp_sep:.3f} f(alpha), non-circulatory gain '
                          f'{law.g_am_moment:g} (docs/moment_results.md)')}
    return r, d, f'vortex model (LESP_c {params.lesp_crit:g})', m


NPAM_KEYS = ('model', 'converged', 'iterations', 'mean_fx_in', 'mean_fz_in', 'mean_fx',
             'mean_fz', 'mean_ct', 'mean_cz', 'u_i', 'w_i', 'cl0', 'mean_force_source',
             'option1_matches', 'moment_model')


def cmd_predict(args) -> int:
    """``npam predict``: NPAM (or another model), reported and compared with a reference.

    With ``--model extended|vortex`` the summary, the statistics, ``--csv`` and
    the means are that model's; NPAM's own numbers are kept under ``npam``
    (JSON) and drawn beside it.
    """
    ref = _load_reference(args.reference)
    if ref is not None:
        motion = reference_motion(ref, f'reference {args.reference}')
        if motion is not None and not is_periodic(motion):
            raise CliError(f'reference {args.reference} is a maneuver (its motion does not '
                           'repeat): allowed a periodic reference; predict gives one period '
                           '(compare a maneuver with: npam compare --reference '
                           f'{args.reference} --param model:=vortex)')
    name, kin, coeffs = model_from_args(args, ref)
    r, source = run_model(args, kin, coeffs, name, ref)
    out = _result_dict(name, r, source)
    m, out['moment_model'] = npam_moment_of(r, name)
    npam_label = f'NPAM option {r.option} ({r.e_model})'
    series = {npam_label: (r.t, r.ct, r.cz, moment_coefficient(m))}
    label = npam_label
    if args.model in ('extended', 'vortex'):
        out['npam'] = {k: out.pop(k) for k in NPAM_KEYS if k in out}
        if args.model == 'extended':   # NPAM above chose the Option 1 means
            r, extra, label = _extended_prediction(args, kin, (r.mean_fx_in, r.mean_fz_in))
            m = r.m
            if args.option == 1:
                extra.update(mean_fx_in=out['npam']['mean_fx_in'],
                             mean_fz_in=out['npam']['mean_fz_in'],
                             mean_force_source=out['npam']['mean_force_source'])
        else:
            r, extra, label, m = _vortex_prediction(args, kin)
        out.update(extra)
        # compared, written and plotted from here on
        series[label] = (r.t, r.ct, r.cz, moment_coefficient(m))
    out['mean_cm'] = float(np.mean(moment_coefficient(m)))
    comp = None
    if ref is not None:
        for w in check_reference(ref, kin, f'reference {args.reference}', r.fx, r.fz):
            print(f'npam: warning: {w}', file=sys.stderr)
        comp = compare_series(r.t, r.ct, r.cz, ref, kin, cm=moment_coefficient(m))
        out['comparison'] = comp.as_dict()
        ref1, ref_label = _reference_label(ref, kin, args.reference)
        series[ref_label] = (ref1.t_hat, ref1.ct, ref1.cz,
                             None if ref1.m_hat is None else moment_coefficient(ref1.m_hat))
    title = f'{name}: ' + (npam_label if args.model == 'npam' else f'{label} and {npam_label}')
    if args.csv:
        meta = {'case': case_of(name), 'source': 'npam_ros ' + (
            out['model'] if args.model != 'npam' else
            f'NPAM option {args.option} E {args.e_model}')}
        write_force_history(args.csv, ForceHistory(r.t, r.fx, r.fz, kin.plunge(r.t),
                                                   kin.pitch(r.t), metadata=meta,
                                                   kinematics=kin, m_hat=m))
        out['csv'] = str(args.csv)
    if args.plot:
        out['plot'] = _plot(args.plot, title, kin, series,
                            ref_label if ref is not None else None)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    rows = _result_rows(out)
    if args.model == 'extended':
        rows.insert(2, ('', f"fitted on {len(out['fitted_on'])} case(s); NPAM Option "
                            f"{args.option} gives mean Ct, Cz {out['npam']['mean_ct']:+.6f}  "
                            f"{out['npam']['mean_cz']:+.6f}"))
    elif args.model == 'vortex':
        rows.insert(2, ('', f"pivot c/4; NPAM Option {args.option} gives mean Ct, Cz "
                            f"{out['npam']['mean_ct']:+.6f}  {out['npam']['mean_cz']:+.6f}"))
        if out.get('pitch_added_mass_gain', 1.0) != 1.0:
            rows.insert(3, ('', f"pitch-coupled added mass of the force at gain "
                                f"{out['pitch_added_mass_gain']:.3f} (theory 1; vortex file)"))
    rows.append(('moment', out['moment_model']))
    if comp is not None:
        rows += [('vs reference', f'{args.reference} ({reference_kind(ref)})'),
                 ('statistics of', out['model'])] + stats_rows(comp)
    if args.csv:
        rows.append(('forces written to', str(args.csv)))
    if args.plot:
        rows.append(('plot written to', out['plot']))
    print(table(rows))
    return 0


def cmd_fit(args) -> int:
    """``npam fit``: chapter-3 constants and statistics of a force history."""
    hist = _read_history('forces', args.forces)
    kin = hist.kinematics
    if kin is None:
        kin = model_from_args(args)[1]
    data = hist
    if args.periods is not None:
        data = last_periods(hist, kin.period, args.periods)
    fit = fit_all(data, kin)
    out = fit.as_dict()
    name = hist.metadata.get('case')
    thesis = cases.thesis_case(name) if name in cases.CASE_NAMES else None
    if args.plot:
        m1 = whole_periods(hist, kin.period)[1]   # the fit used the last N whole periods
        out['plot'] = plot_forces_periods(
            hist, kin.period, path=args.plot, periods=tuple(range(m1 - args.periods, m1))
            if args.periods is not None else None,
            title=f'{name or args.forces}: F_hat over ' + (
                f'the {args.periods} fitted periods' if args.periods is not None
                else 'the last two periods'))
    if args.json:
        out['case'] = name
        print(json.dumps(out, indent=2, default=float))
        return 0
    rows = [('file', f'{args.forces} ({fit.n_samples} samples, {fit.n_pos} with '
                     f'alpha_eff > 0)')]
    pairs = [('Cl+ (table 3.5)', fit.cl_pos, 'cl_pos'), ('Cl- (table 3.5)', fit.cl_neg, 'cl_neg'),
             ('K1 (table 3.3)', fit.k1_alpha2, 'k1'), ('K2 (table 3.3)', fit.k2_alpha2, 'k2'),
             ('Cd+ (table 3.11)', fit.cd_cut_pos, 'cd_pos'),
             ('Cd- (table 3.11)', fit.cd_cut_neg, 'cd_neg'),
             ('E+ (table 3.12)', fit.e_pos, 'e_pos'), ('E- (table 3.12)', fit.e_neg, 'e_neg')]
    for label, value, key in pairs:
        extra = f'   thesis {thesis.extras[key]:+.4f}' if thesis is not None else ''
        rows.append((label, f'{value:+.4f}{extra}'))
    for label, st in (('Cl = 2 pi alpha (3.2)', fit.stats_cl_linear),
                      ('Cd = K1+K2 alpha^2 (3.4)', fit.stats_cd_alpha2),
                      ('Cl constant (3.6)', fit.stats_cl_constant),
                      ('Cd = K1+K2 Cl^2 (3.9)', fit.stats_cd_cl2),
                      ('E constant (3.13)', fit.stats_e_constant),
                      ('E = Cl/Cd(alpha^2) (3.14)', fit.stats_e_parabolic)):
        rows.append((label, f'eps_avg {st.eps_avg:.4f}  eps_max {st.eps_max:.4f}  '
                            f'sigma {st.sigma:.4f}'))
    if args.plot:
        rows.append(('plot written to', out['plot']))
    print(table(rows))
    return 0


def estimator_config(params: Sequence[str]):
    """The offline estimator's configuration from ``NAME:=VALUE`` items (YAML values).

    Checked as the node checks its start-up values
    (:func:`npam_ros.estimator.parameters.check_overrides`); stroke updates
    inline (offline, one process).  CliError (one line) names the refused one.
    """
    import yaml
    from npam_ros.estimator.parameters import check_overrides, EstimatorConfig
    values = {}
    for item in params or ():
        name, sep, text = item.partition(':=')
        if not sep or not name.strip():
            raise CliError(f'--param {item!r} is invalid: allowed NAME:=VALUE (an estimator '
                           'parameter, e.g. model:=vortex)')
        try:
            values[name.strip()] = yaml.safe_load(text) if text.strip() else ''
        except yaml.YAMLError:
            values[name.strip()] = text
    values.setdefault('update_worker', 'inline')
    refused = check_overrides(values)
    if refused:
        raise CliError('estimator parameter refused: ' + '; '.join(r for _, r in refused))
    return EstimatorConfig().with_values(values)


def _compare_maneuver(args, ref: ForceHistory, motion, out: dict) -> int:
    """``npam compare`` of a maneuver reference: sample by sample in time after one period.

    The model is a ``--bag`` recording (its time origin the bag's,
    :func:`npam_ros.io.bag_forces.time_origin_ns`), a ``--model`` force history
    on the motion's t̂, or by default the onboard estimator run offline on the
    maneuver's states (``--param`` sets its parameters); ``--plot`` draws the
    per-stroke ε_avg through the change.
    """
    from npam_ros.analysis.maneuvers import onboard_history, plot_stroke_errors
    given = [f'--{f.replace("_", "-")}' for f in KIN_FLAGS + COEFF_FLAGS + ('case',)
             if getattr(args, f, None) is not None]
    if given:
        raise CliError(f'{given[0]} is invalid with a maneuver reference: allowed none (the '
                       "reference's metadata motion is the motion compared)")
    if args.bag:
        origin = time_origin_ns(Path(args.reference), motion) \
            if Path(args.reference).suffix == '.mcap' or Path(args.reference).is_dir() \
            else time_origin_ns(Path(args.bag), motion)
        model = model_from_bag(Path(args.bag), None, origin_ns=origin)
        label = f'recorded wrench of {Path(args.bag).name}'
    elif args.model:
        model = _read_history('--model', args.model)
        other = reference_motion(model, f'model {args.model}')
        if other is not None and motion_dict(other) != motion_dict(motion):
            raise CliError(f'model {args.model}: metadata motion = {motion_dict(other)} is '
                           f'invalid: allowed the reference\'s {motion_dict(motion)}')
        label = args.model
    else:
        cfg = estimator_config(args.param)
        model = onboard_history(ref, cfg)
        label = (f'onboard estimator offline (run_offline), model {cfg.model}'
                 + (f', vortex_path {cfg.vortex_path}' if cfg.model == 'vortex' else '')
                 + (f', accelerations {cfg.accelerations}' if cfg.model != 'npam' else ''))
    comp = compare_in_time(model, ref, motion)
    ratio = during_over_after(comp.strokes)
    out.update(model=label, maneuver=ref.metadata.get('maneuver', ''),
               comparison=dict(comp.as_dict(), during_over_after=ratio))
    if args.plot:
        out['plot'] = plot_stroke_errors({label: {'ct': comp.ct, 'cz': comp.cz,
                                                  'strokes': comp.strokes}},
                                         f'{Path(args.reference).name}: ε_avg per stroke',
                                         change_window(motion), args.plot)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        rows = [('model', label), ('reference', f'{args.reference} ({reference_kind(ref)}'
                                                + (f'; {out["maneuver"]})' if out['maneuver']
                                                   else ')'))]
        rows += stats_rows(comp) + [('during / after', f'Ct {ratio["ct"]:.3f}, Cz '
                                                       f'{ratio["cz"]:.3f} (mean stroke '
                                                       'eps_avg during the change over after '
                                                       'it)')]
        rows += stroke_rows(comp)
        if args.plot:
            rows.append(('plot written to', out['plot']))
        print(table(rows))
    return _thresholds(args, comp)


def _thresholds(args, comp) -> int:
    """1 (and one ``npam: FAIL`` line) past ``--max-eps-ct/-cz/-cm``, else 0."""
    failed = threshold_failures(args, comp)
    if failed:
        print('npam: FAIL: ' + '; '.join(failed), file=sys.stderr)
        return 1
    return 0


def _cm(hist: ForceHistory) -> Optional[np.ndarray]:
    """``C_m = 2 M̂`` of a history, None without a moment."""
    return None if hist.m_hat is None else moment_coefficient(hist.m_hat)


def cmd_compare(args) -> int:
    """``npam compare``: model (NPAM, --model file, or --bag) against a reference.

    Every model is compared as :mod:`npam_ros.analysis.comparison` says: for a
    periodic reference both reduced to one period, compared at the
    reference's phase points; for a maneuver (metadata motion not harmonic)
    sample by sample in time after the first period (:func:`_compare_maneuver`).
    """
    ref = _load_reference(args.reference)
    out = {'reference': args.reference}
    motion = reference_motion(ref, f'reference {args.reference}')
    if motion is not None and not is_periodic(motion):
        return _compare_maneuver(args, ref, motion, out)
    if args.param:
        raise CliError(f'--param {args.param[0]} is invalid with a periodic reference: allowed '
                       'only with a maneuver reference (the estimator run offline on its '
                       'states)')
    name, kin, coeffs = model_from_args(args, ref)
    if args.bag:
        prov = bag_provenance(Path(args.bag))
        bag_kin = kinematics_from_provenance(prov) or (
            cases.thesis_case(prov['case']).kinematics if prov.get('case') in cases.CASE_NAMES
            else None)
        if bag_kin is not None and args.case is None and \
                all(getattr(args, f) is None for f in KIN_FLAGS):
            kin = bag_kin  # the bag's own motion: the reference must match it
        check_bag_period(Path(args.bag), kin)
        model = model_from_bag(Path(args.bag), kin)
        label = f'recorded wrench of {Path(args.bag).name}'
    elif args.model:
        model = _read_history('--model', args.model)
        check_reference(model, kin, f'model {args.model}')
        label = args.model
    else:
        r, source = run_model(args, kin, coeffs, name, ref)
        out.update(_result_dict(name, r, source))
        m, out['moment_model'] = npam_moment_of(r, name)
        model = ForceHistory(r.t, r.fx, r.fz, kinematics=kin, m_hat=m)
        label = f'NPAM option {r.option} ({r.e_model})'
    warnings = check_reference(ref, kin, f'reference {args.reference}', model.fx_hat,
                               model.fz_hat)
    for w in warnings:
        print(f'npam: warning: {w}', file=sys.stderr)
    if warnings:
        out['warnings'] = warnings
    comp = compare_periods(model, ref, kin)
    out['comparison'] = comp.as_dict()
    if args.plot:
        ref1, ref_label = _reference_label(ref, kin, args.reference)
        m1 = one_period(model, kin)
        out['plot'] = _plot(args.plot, f'{name}: {label} vs reference, one period', kin,
                            {label: (m1.t_hat, m1.ct, m1.cz, _cm(m1)),
                             ref_label: (ref1.t_hat, ref1.ct, ref1.cz, _cm(ref1))}, ref_label)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        rows = [('model', label), ('reference', args.reference)]
        if out.get('moment_model'):
            rows.append(('moment', out['moment_model']))
        rows += stats_rows(comp)
        rows += stroke_rows(comp)
        if args.plot:
            rows.append(('plot written to', out['plot']))
        print(table(rows))
    return _thresholds(args, comp)


def cmd_report(args) -> int:
    """``npam report``: the thesis's tables and figures on our reference data."""
    ref_dir = args.reference_dir or default_reference_dir()
    analyses = write_report(ref_dir, args.out, args.img_dir)
    if args.json:
        def models(a):
            return {f'option{o}_{e}': ({'ct': m['ct'].as_dict(), 'cz': m['cz'].as_dict()}
                                       if 'ct' in m else m) for (o, e), m in a.models.items()}
        print(json.dumps({a.name: {'fit': a.fit.as_dict(), 'models': models(a)}
                          for a in analyses}, indent=2, default=float))
    else:
        print(f'report on {len(analyses)} case(s) written to {args.out} '
              f'(figures in {args.img_dir})')
    return 0


# ---------------------------------------------------------------------------

class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, as every other ``npam`` error."""

    def error(self, message: str):
        """``npam <cmd>: error: …`` and a pointer to ``--help``; exit status 2."""
        self.exit(2, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


def build_parser() -> argparse.ArgumentParser:
    """The ``npam`` argument parser."""
    parser = OneLineParser(prog='npam', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True, parser_class=OneLineParser)
    p = sub.add_parser('predict', help='run NPAM (or the extended model) on a case or '
                       'explicit inputs')
    _add_model_args(p)
    p.add_argument('--model', choices=('npam', 'extended', 'vortex'), default='npam',
                   help='npam (default), the extended model (docs/extended_model.md) or the '
                        'vortex model (docs/vortex_model.md, ~4 s); the statistics, --csv '
                        'and the plot follow it')
    p.add_argument('--extended-file', help="extended-model JSON (default: the shipped one)")
    p.add_argument('--vortex-file', help='vortex-model JSON (default: the shipped one)')
    p.add_argument('--reference', help='reference force history (CSV) or bag to compare')
    p.add_argument('--csv', help='write the predicted force history to this CSV')
    _add_output_args(p)
    p.set_defaults(func=cmd_predict)
    p = sub.add_parser('fit', help='fit chapter-3 constants to a force history')
    p.add_argument('forces', help='force-history CSV (docs/force_history_format.md)')
    p.add_argument('--periods', type=int, help='use only the last N whole periods')
    _add_model_args(p)
    _add_output_args(p)
    p.set_defaults(func=cmd_fit)
    p = sub.add_parser('compare', help='model against a reference: eps_avg, eps_max, sigma')
    p.add_argument('--reference', required=True, help='reference force history or bag')
    p.add_argument('--model', help='model force history (default: run NPAM)')
    p.add_argument('--bag', help='recorded bag whose `wrench` is the model')
    p.add_argument('--max-eps-ct', type=threshold, help='exit 1 if Ct eps_avg exceeds this')
    p.add_argument('--max-eps-cz', type=threshold, help='exit 1 if Cz eps_avg exceeds this')
    p.add_argument('--max-eps-cm', type=threshold,
                   help='exit 1 if Cm eps_avg exceeds this (or either side has no moment)')
    p.add_argument('--param', action='append', metavar='NAME:=VALUE',
                   help='maneuver reference without --model/--bag: an estimator parameter of '
                        'the offline run (e.g. --param model:=vortex --param '
                        'vortex_path:=march)')
    _add_model_args(p)
    _add_output_args(p)
    p.set_defaults(func=cmd_compare)
    for name, helptext in (('demo', 'replay a bundled bag through estimator and recorder, '
                                    'compare and plot (the main job)'),
                           ('replay-test', 'replay BAG through a fresh estimator; exit 1 on '
                                           'drops or past the thresholds')):
        p = sub.add_parser(name, help=helptext)
        if name == 'demo':
            p.add_argument('--bag', help='bag to replay (default bags/case_1003.mcap)')
            p.add_argument('--one-model', action='store_true',
                           help='replay through the configured model only (default: also '
                                'through the extended and vortex models, drawn together in '
                                'OUT/models.png)')
        else:
            p.add_argument('bag', help='MCAP bag with plunge_state and pitch_state')
            p.add_argument('--reference', help='reference force history or bag (default: the '
                                               "bag's dns/wrench or its case's bundled data)")
            p.add_argument('--max-eps-ct', type=threshold, help='Ct eps_avg threshold')
            p.add_argument('--max-eps-cz', type=threshold, help='Cz eps_avg threshold')
            p.add_argument('--max-eps-cm', type=threshold,
                           help='Cm eps_avg threshold (fails when a side has no moment)')
            p.add_argument('--settle-periods', type=float, default=0.0, metavar='N',
                           help='leave the first N periods of the recording out of the '
                                'comparison (the estimator runs on nominal kinematics until '
                                'its first identification)')
        p.add_argument('--params-file', help='estimator parameters (default '
                                             'config/estimator.yaml)')
        p.add_argument('--param', action='append', metavar='NAME:=VALUE',
                       help="estimator parameter override, e.g. --param \"case:='0002'\"")
        p.add_argument('--rate', type=float, default=1.0, help='replay rate factor')
        p.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID for the run')
        p.add_argument('--out', default=f'out/{name}', help='output directory')
        p.add_argument('--strokes', action='store_true', help='per-stroke statistics too')
        p.add_argument('--json', action='store_true', help='print JSON instead of a table')
        p.set_defaults(func=cmd_demo if name == 'demo' else cmd_replay_test)
    p = sub.add_parser('report', help="the thesis's tables on our Navier-Stokes data")
    p.add_argument('--reference-dir', help='directory of <case>.csv reference histories '
                                           '(default: the bundled ones)')
    p.add_argument('--out', default='docs/dns_report.md', help='Markdown report path')
    p.add_argument('--img-dir', default='docs/img/dns', help='directory for the figures')
    p.add_argument('--json', action='store_true', help='also print the numbers as JSON')
    p.set_defaults(func=cmd_report)
    study.add_parser(sub)
    bag_cmd.add_parser(sub)
    p = sub.add_parser('params-file', help="the estimator's parameters with their defaults, as "
                       'a ROS 2 parameters file (config/estimator.yaml)')
    p.add_argument('--out', help='file to write (default: print it)')
    p.set_defaults(func=cmd_params_file)
    p = sub.add_parser('fastdds-profile', help='write the high-rate Fast DDS profile for your '
                       'publishers (export FASTRTPS_DEFAULT_PROFILES_FILE=FILE)')
    p.add_argument('--out', help='file to write (default: print it)')
    p.set_defaults(func=cmd_fastdds_profile)
    return parser


def cmd_params_file(args) -> int:
    """``npam params-file``: every estimator parameter and its default, as YAML."""
    text = params_yaml()
    if not args.out:
        sys.stdout.write(text)
        return 0
    Path(args.out).write_text(text, encoding='utf-8')
    print(f'wrote {args.out}: start the estimator with --ros-args --params-file {args.out}')
    return 0


def cmd_fastdds_profile(args) -> int:
    """``npam fastdds-profile``: the profile npam-recorder and npam-replay use for themselves."""
    xml = dds_profile.profile_xml(dds_profile.localhost_only(os.environ))
    if not args.out:
        sys.stdout.write(xml)
        return 0
    Path(args.out).write_text(xml, encoding='utf-8')
    print(f'wrote {args.out}: export FASTRTPS_DEFAULT_PROFILES_FILE={os.path.abspath(args.out)} '
          'in the processes that publish at high rates'
          + (' (UDP on 127.0.0.1 only, as ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)'
             if dds_profile.localhost_only(os.environ) else ''))
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``npam`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError, CliError, RuntimeError) as exc:
        print(f'npam: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
