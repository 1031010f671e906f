"""The estimator's logic without ROS: configuration, updates, per-sample forces.

``npam_ros.nodes.estimator`` is a thin adapter around :class:`EstimatorCore`:
it turns messages into calls and the returned events into messages.  All of
the behaviour the node promises is here and testable without DDS:

* :data:`PARAMETERS` — every declared parameter with its default (the values
  of ``config/estimator.yaml``), unit, range or choices; :func:`check_parameter`
  and :meth:`EstimatorConfig.validate` give the reason a value is rejected,
  always as ``"<name> = <value> is invalid: allowed <range>"``.
* :func:`compute_update` — one NPAM update (thesis figs. 3.1 / 3.2): SI
  kinematics → nondimensional (eq. 2.30) → coefficients (named case, explicit
  constants, or the thesis table nearest the identified θm, φ) →
  :func:`npam_ros.force_model.predict` (induced velocity eq. 2.76, then
  ``C_L0`` eq. 2.43 for Option 1 or the Option 2 fixed point).
* :class:`EstimatorCore` — pairs the streams, evaluates the force of every
  paired sample with the current update, detects strokes, accumulates the
  stroke mean, identifies the kinematics of the last full period at each
  stroke end and schedules the next update.

Frames.  The model works in the thesis frame (x downstream, z up, θ nose up).
The published frame ``wing`` follows REP-103 (x forward, y left, z up): it is
the model frame turned 180° about z, so ``F_x,wing = −F_x,model`` (thrust
positive), ``F_y,wing = 0``, ``F_z,wing = F_z,model`` (lift positive), see
:func:`to_wing_frame`.  Option 1's input means are given in that frame too.

Update timing (deterministic).  An update requested at the stroke end with
stamp ``t_e`` takes effect at the next stroke end (``update_at =
next_stroke``, the default: the worker has a whole stroke to compute it), or
at the first paired sample with stamp ``≥ t_e + update_delay``
(``update_at = delay``); never at the stroke-end sample itself.  If it is
not computed by then, the core waits for it (counted in ``late_updates``).
So the force of every sample is a function of the sample stream and the
configuration only, whether updates run inline or in a worker thread or
process, and an offline run reproduces it exactly.
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future
from dataclasses import dataclass, fields, replace
from functools import lru_cache
import math
import os
import re
import time
from typing import Any, Callable, Deque, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from .cases import CASE_NAMES, in_validity_envelope, nearest_case, THESIS_H0, THESIS_K, \
    THESIS_THETA0_DEG, thesis_case
from .coefficients import Coefficients, E_MODELS
from .dimensional import KinematicsSI, Scale
from .extended_defaults import DEFAULT_PATH as DEFAULT_EXTENDED, load_extended
from .force_model import predict, WingState
from .unsteady import ExtendedModel, ExtendedState
from .vortex import VortexParams
from .vortex_fit import DEFAULT_CONSTANTS as DEFAULT_VORTEX, load_constants as \
    load_vortex_constants
from .vortex_onboard import compute_table, table_key, VortexSampler, VortexTable
from .identification import identify_period, Identification, Pairer, PairedSample, \
    StrokeDetector
from .validation import interval

COEFFICIENT_SOURCES = ('case', 'explicit', 'table')
MODELS = ('npam', 'extended', 'vortex')
NOMINAL_SAMPLE_DT = 1e-3
"""Sample interval [s] assumed by the extended model's lag before the first identification."""
U_INF_SOURCES = ('parameter', 'topic')
RELIABILITIES = ('best_effort', 'reliable')
UPDATE_WORKERS = ('process', 'thread', 'inline')
UPDATE_AT = ('next_stroke', 'delay')
_NEVER = 2 ** 63 - 1
MAX_GAP_NS = 1_000_000_000
"""A gap longer than this between paired samples restarts the strokes (1 s)."""
MAX_STROKE_SAMPLES = 200_000
"""A stroke longer than this (200 s at 1 kHz) is abandoned (no reversal)."""
NO_REVERSAL_PERIODS = 5.0
"""A stroke longer than this many nominal periods gives a WARN (no plunge reversal)."""
DROPOUT_FACTOR = 1.5
"""A stamp gap beyond this many sample periods of a stream counts as lost samples."""
PERIOD_AVERAGING = 64
"""Samples over which a stream's sample period is averaged (exponentially)."""
SILENT_STREAM_NS = 250_000_000
"""A stream whose newest stamp is this far behind the other stream's is silent (0.25 s)."""
EXTRAPOLATION = 0.1
"""k, h0/c and θ0 further than this (relative) from the thesis's database give a WARN."""


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: default, meaning, unit and allowed values."""

    name: str
    default: Any
    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    choices: Optional[Tuple[str, ...]] = None
    read_only: bool = False
    unit: str = ''


_C1003 = thesis_case('1003').coefficients

PARAMETERS: Tuple[ParamSpec, ...] = (
    ParamSpec('chord', 0.03, 'airfoil chord c', 1e-6, 100.0, unit='m'),
    ParamSpec('span', 0.1, 'span b the force is reported for', 1e-6, 1000.0, unit='m'),
    ParamSpec('pivot', 0.25, 'pitch axis (fraction of chord from the leading edge); '
              'NPAM forces do not depend on it, the extended model\'s added-mass and '
              'rotational terms do; torque is reported as zero', 0.0, 1.0),
    ParamSpec('rho', 1.2, 'fluid density', 1e-6, 2000.0, unit='kg/m^3'),
    ParamSpec('u_inf', 0.5, 'free-stream speed used when u_inf_source is parameter, and as '
              'fallback when the u_inf topic is silent', 1e-6, 1000.0, unit='m/s'),
    ParamSpec('u_inf_source', 'parameter', 'where U_inf comes from: parameter | topic '
              '(std_msgs/Float64 on u_inf)', choices=U_INF_SOURCES),
    ParamSpec('u_inf_timeout', 1.0, 'a u_inf topic value older than this is stale; the '
              'parameter is used instead', 1e-3, 3600.0, unit='s'),
    ParamSpec('model', 'npam', 'force model: npam (thesis NPAM, constants per coefficient_'
              'source) | extended (NPAM momentum core + added mass, rotational circulation, '
              'Wagner lag; global constants from extended_file) | vortex (extended model plus '
              'the periodic correction of the discrete-vortex model of vortex_file, computed '
              'in the background per identified motion)', choices=MODELS),
    ParamSpec('option', 2, 'induced velocity from: 1 (the mean_force_* inputs) or 2 (the '
              'self-consistent iteration); NPAM Option 1/2 with model npam', 1, 2),
    ParamSpec('extended_file', '', 'extended-model file (JSON, npam_ros.extended_defaults); '
              "'' = the shipped fit on our OpenFOAM cases"),
    ParamSpec('vortex_file', '', 'vortex-model parameters (JSON, npam_ros.vortex_fit); '
              "'' = the shipped choice on our OpenFOAM cases (model vortex)"),
    ParamSpec('kinematic_viscosity', 1.5e-5, 'kinematic viscosity nu of the fluid: the '
              'vortex model\'s skin friction uses Re = U_inf c / nu', 1e-9, 1.0,
              unit='m^2/s'),
    ParamSpec('e_model', 'constant', 'efficiency model: constant | parabolic',
              choices=E_MODELS),
    ParamSpec('coefficient_source', 'case', 'constants from: case (named thesis case) | '
              'explicit (cl_pos..cd_neg) | table (thesis case nearest the identified '
              'theta_m, phi)', choices=COEFFICIENT_SOURCES),
    ParamSpec('case', '1003', 'thesis case name for coefficient_source = case',
              choices=CASE_NAMES),
    ParamSpec('cl_pos', _C1003.cl_pos, 'explicit Cl for alpha_eff > 0', -100.0, 100.0),
    ParamSpec('cl_neg', _C1003.cl_neg, 'explicit Cl for alpha_eff < 0', -100.0, 100.0),
    ParamSpec('k1', _C1003.k1, 'explicit parabolic drag K1', -100.0, 100.0),
    ParamSpec('k2', _C1003.k2, 'explicit parabolic drag K2 (alpha in rad)', -1000.0, 1000.0),
    ParamSpec('cd_pos', _C1003.cd_pos, 'explicit mean Cd for alpha_eff > 0', -100.0, 100.0),
    ParamSpec('cd_neg', _C1003.cd_neg, 'explicit mean Cd for alpha_eff < 0', -100.0, 100.0),
    ParamSpec('tolerance', 1e-8, 'Option 2 fixed-point tolerance on the mean forces '
              '(nondimensional)', 1e-14, 1e-2),
    ParamSpec('max_iterations', 200, 'Option 2 iteration limit', 1, 10000),
    ParamSpec('mean_force_x', 0.00017911564,
              'Option 1 input mean force along wing x (forward, thrust > 0); default: the '
              'Option 2 self-consistent mean of the nominal case 1003 at the default scale',
              -1e6, 1e6, unit='N'),
    ParamSpec('mean_force_z', 0.00048661142,
              'Option 1 input mean force along wing z (up); default as mean_force_x',
              -1e6, 1e6, unit='N'),
    ParamSpec('nominal_h0', 0.03, 'nominal plunge amplitude, used before the first complete '
              'period', 1e-9, 100.0, unit='m'),
    ParamSpec('nominal_frequency', 3.740, 'nominal flapping frequency', 1e-6, 1e4, unit='Hz'),
    ParamSpec('nominal_theta_m', math.radians(10.0), 'nominal mean pitch',
              -1.5707, 1.5707, unit='rad'),
    ParamSpec('nominal_theta0', math.radians(30.0), 'nominal pitch amplitude', 0.0, 1.5707,
              unit='rad'),
    ParamSpec('nominal_phi', math.radians(90.0), 'nominal pitch phase ahead of plunge',
              -2 * math.pi, 2 * math.pi, unit='rad'),
    ParamSpec('beta', 0.0, 'stroke-plane tilt from vertical toward downstream',
              -1.5707, 1.5707, unit='rad'),
    ParamSpec('pairing_tolerance', 0.002, 'largest stamp distance of a pitch sample used to '
              'interpolate the pitch at a plunge stamp', 1e-9, 10.0, unit='s'),
    ParamSpec('reversal_hysteresis', 0.01, 'plunge-velocity band a reversal must cross '
              '(noise rejection)', 0.0, 100.0, unit='m/s'),
    ParamSpec('update_at', 'next_stroke', 'when a stroke-end update takes effect: '
              'next_stroke (at the following stroke end: the update has a whole stroke to '
              'run) | delay (update_delay after its stroke end); deterministic either way',
              choices=UPDATE_AT),
    ParamSpec('update_delay', 0.05, 'with update_at = delay: stamp delay after a stroke end '
              'at which the new update is applied', 0.0, 10.0, unit='s'),
    ParamSpec('max_rel_rms', 0.1, 'largest normalised residual RMS of a valid '
              'identification', 1e-9, 10.0),
    ParamSpec('frame_id', 'wing', 'frame_id of the published wrenches (REP-103: x forward, '
              'y left, z up)'),
    ParamSpec('plunge_joint', 'plunge', 'joint name of the plunge (prismatic, up +) in '
              'JointState', read_only=True),
    ParamSpec('pitch_joint', 'pitch', 'joint name of the pitch (nose up +) in JointState',
              read_only=True),
    ParamSpec('use_joint_states', False, 'take both joints from one joint_states topic '
              'instead of plunge_state and pitch_state', read_only=True),
    ParamSpec('qos_depth', 1000, 'depth of the state subscriptions (1 s at 1 kHz)', 1, 100000,
              read_only=True),
    ParamSpec('qos_reliability', 'best_effort', 'state subscriptions: best_effort (sensor '
              'data; matches any publisher) | reliable', choices=RELIABILITIES,
              read_only=True),
    ParamSpec('update_worker', 'process', 'where stroke updates run: process (a worker '
              'process: no GIL shared with the sample path) | thread | inline',
              choices=UPDATE_WORKERS, read_only=True),
    ParamSpec('diagnostics_period', 1.0, 'period of the heartbeat diagnostics', 0.01, 3600.0,
              read_only=True, unit='s'),
)
SPECS: Dict[str, ParamSpec] = {p.name: p for p in PARAMETERS}


def _fmt(value) -> str:
    return repr(value) if isinstance(value, str) else f'{value:.6g}' if isinstance(
        value, float) else str(value)


def normalize_value(name: str, value):
    """Accept ``case`` given as an integer (``-p case:=1003`` parses as one)."""
    if name == 'case' and isinstance(value, int) and not isinstance(value, bool):
        return f'{value:04d}'
    return value


def check_parameter(name: str, value) -> Optional[str]:
    """Return ``None`` if ``value`` is allowed for parameter ``name``, else the reason."""
    spec = SPECS.get(name)
    if spec is None:
        return f'{name} is invalid: not a parameter of the estimator'
    value = normalize_value(name, value)
    d = spec.default
    if isinstance(d, bool):
        ok_type = isinstance(value, bool)
    elif isinstance(d, int):
        ok_type = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(d, float):
        ok_type = isinstance(value, (int, float)) and not isinstance(value, bool)
    else:
        ok_type = isinstance(value, str)
    if not ok_type:
        return (f'{name} = {value!r} is invalid: allowed a value of type '
                f'{type(d).__name__}')
    unit = f' {spec.unit}' if spec.unit else ''
    if spec.choices is not None and value not in spec.choices:
        return f'{name} = {value!r} is invalid: allowed one of {", ".join(spec.choices)}'
    if spec.low is not None or spec.high is not None:
        if not math.isfinite(float(value)) or not spec.low <= value <= spec.high:
            return (f'{name} = {_fmt(value)}{unit} is invalid: allowed '
                    f'{interval(spec.low, spec.high)}{unit}')
    if name == 'frame_id' and not value.strip():
        return "frame_id = '' is invalid: allowed a non-empty frame name"
    return None


@dataclass(frozen=True)
class EstimatorConfig:
    """All parameters of the estimator (SI units, angles in rad); see :data:`PARAMETERS`."""

    chord: float = SPECS['chord'].default
    span: float = SPECS['span'].default
    pivot: float = SPECS['pivot'].default
    rho: float = SPECS['rho'].default
    u_inf: float = SPECS['u_inf'].default
    u_inf_source: str = SPECS['u_inf_source'].default
    u_inf_timeout: float = SPECS['u_inf_timeout'].default
    model: str = SPECS['model'].default
    option: int = SPECS['option'].default
    extended_file: str = SPECS['extended_file'].default
    vortex_file: str = SPECS['vortex_file'].default
    kinematic_viscosity: float = SPECS['kinematic_viscosity'].default
    e_model: str = SPECS['e_model'].default
    coefficient_source: str = SPECS['coefficient_source'].default
    case: str = SPECS['case'].default
    cl_pos: float = SPECS['cl_pos'].default
    cl_neg: float = SPECS['cl_neg'].default
    k1: float = SPECS['k1'].default
    k2: float = SPECS['k2'].default
    cd_pos: float = SPECS['cd_pos'].default
    cd_neg: float = SPECS['cd_neg'].default
    tolerance: float = SPECS['tolerance'].default
    max_iterations: int = SPECS['max_iterations'].default
    mean_force_x: float = SPECS['mean_force_x'].default
    mean_force_z: float = SPECS['mean_force_z'].default
    nominal_h0: float = SPECS['nominal_h0'].default
    nominal_frequency: float = SPECS['nominal_frequency'].default
    nominal_theta_m: float = SPECS['nominal_theta_m'].default
    nominal_theta0: float = SPECS['nominal_theta0'].default
    nominal_phi: float = SPECS['nominal_phi'].default
    beta: float = SPECS['beta'].default
    pairing_tolerance: float = SPECS['pairing_tolerance'].default
    reversal_hysteresis: float = SPECS['reversal_hysteresis'].default
    update_at: str = SPECS['update_at'].default
    update_delay: float = SPECS['update_delay'].default
    max_rel_rms: float = SPECS['max_rel_rms'].default
    frame_id: str = SPECS['frame_id'].default
    plunge_joint: str = SPECS['plunge_joint'].default
    pitch_joint: str = SPECS['pitch_joint'].default
    use_joint_states: bool = SPECS['use_joint_states'].default
    qos_depth: int = SPECS['qos_depth'].default
    qos_reliability: str = SPECS['qos_reliability'].default
    update_worker: str = SPECS['update_worker'].default
    diagnostics_period: float = SPECS['diagnostics_period'].default

    def validate(self) -> 'EstimatorConfig':
        """Raise ValueError with the reason of the first invalid field; return self."""
        for f in fields(self):
            reason = check_parameter(f.name, getattr(self, f.name))
            if reason:
                raise ValueError(reason)
        if self.coefficient_source == 'explicit':
            try:
                self.explicit_coefficients()
            except ValueError as exc:
                raise ValueError(f'explicit coefficients are invalid: {exc}') from None
        if self.model in ('extended', 'vortex'):
            try:
                self.extended_model()
            except ValueError as exc:
                raise ValueError(f'extended_file = {self.extended_file!r} is invalid: '
                                 f'{exc}') from None
        if self.model == 'vortex':
            try:
                self.vortex_params()
            except ValueError as exc:
                raise ValueError(f'vortex_file = {self.vortex_file!r} is invalid: '
                                 f'{exc}') from None
        return self

    def vortex_params(self) -> VortexParams:
        """The vortex-model parameters of ``vortex_file`` (ValueError naming the bad field)."""
        return _load_vortex(self.vortex_file)

    def extended_model(self) -> ExtendedModel:
        """The extended model of ``extended_file`` (ValueError naming the bad field)."""
        return _load_extended(self.extended_file).model

    def with_values(self, values: Dict[str, Any]) -> 'EstimatorConfig':
        """A validated copy with ``values`` changed (ValueError with the reason)."""
        ints = {'option', 'max_iterations', 'qos_depth'}
        values = {k: normalize_value(k, v) for k, v in values.items()}
        clean = {k: (float(v) if isinstance(SPECS[k].default, float) and k not in ints
                     and isinstance(v, int) and not isinstance(v, bool) else v)
                 for k, v in values.items() if k in SPECS}
        for k in values:
            if k not in SPECS:
                raise ValueError(f'{k} is invalid: not a parameter of the estimator')
        return replace(self, **clean).validate()

    @property
    def scale(self) -> Scale:
        """Physical scale with the parameter U∞."""
        return Scale(self.chord, self.span, self.rho, self.u_inf, self.pivot)

    @property
    def nominal_kinematics(self) -> KinematicsSI:
        """Kinematics used before the first complete period."""
        return KinematicsSI(self.nominal_h0, self.nominal_frequency, self.nominal_theta_m,
                            self.nominal_theta0, self.nominal_phi, self.beta)

    def explicit_coefficients(self) -> Coefficients:
        """The explicit constants as :class:`Coefficients`."""
        return Coefficients(self.cl_pos, self.cl_neg, self.k1, self.k2, self.cd_pos,
                            self.cd_neg)


def _load_fresh(load: Callable[[Optional[str]], Any], path: str, default) -> Any:
    """``load(path or None)`` ('' = the shipped ``default``), re-read when the file changes."""
    try:
        stamp = os.stat(path or default).st_mtime_ns
    except OSError:
        stamp = -1                  # load raises the error naming the file
    return _load_cached(load, path, stamp)


@lru_cache(maxsize=16)
def _load_cached(load, path: str, mtime_ns: int):
    return load(path or None)


def _load_vortex(path: str) -> VortexParams:
    """The vortex parameters at ``path`` ('' = shipped), re-read when the file changes."""
    return _load_fresh(load_vortex_constants, path, DEFAULT_VORTEX)


def _load_extended(path: str):
    """The extended-model file at ``path`` ('' = shipped), re-read when it changes on disk."""
    return _load_fresh(load_extended, path, DEFAULT_EXTENDED)


def to_wing_frame(fx_model: float, fz_model: float) -> Tuple[float, float, float]:
    """Model-frame force (x downstream, z up) → REP-103 wing frame (x fwd, y left, z up)."""
    return -fx_model, 0.0, fz_model


# --------------------------------------------------------------------------- updates


@dataclass(frozen=True)
class ModelUpdate:
    """One NPAM update and what produced it (diagnostics are built from it).

    ``state`` evaluates the nondimensional force of a sample; ``scale`` turns
    the sample into model units and the force into N.  ``state is None``
    when the update failed (``error`` says why); the previous one stays in use.
    """

    source: str
    kinematics: KinematicsSI
    scale: Scale
    state: Optional[Union[WingState, 'ExtendedSampler']]
    case: str
    option: int
    e_model: str
    converged: bool
    iterations: int
    mean_force_x: float
    mean_force_z: float
    in_envelope: bool
    processing_time: float
    identification: Optional[Identification] = None
    stamp_ns: int = 0
    error: str = ''
    cl0: Optional[float] = None
    model: str = 'npam'
    table: Optional[tuple] = None
    """``model = vortex``: the arguments of :func:`~npam_ros.vortex_onboard.compute_table`."""
    vortex: str = ''
    """``model = vortex``: the correction's state (pending, applied, failed) for diagnostics."""

    @property
    def k(self) -> float:
        """Reduced frequency ``k = 2π f c / U∞`` (eq. 2.30)."""
        return 2.0 * math.pi * self.kinematics.frequency * self.scale.time_unit

    @property
    def near_thesis_kinematics(self) -> bool:
        """k, h0/c and θ0 within 10 % of the thesis's database (1.41, 1, 30°).

        :attr:`in_envelope` checks θm and φ (section 5.1); the thesis's
        conclusions hold for its k, h0/c and θ0 only, hence this second flag.
        """
        kin = self.kinematics
        return (abs(self.k / THESIS_K - 1.0) <= 0.1
                and abs(kin.h0 / self.scale.chord / THESIS_H0 - 1.0) <= 0.1
                and abs(kin.theta0 / math.radians(THESIS_THETA0_DEG) - 1.0) <= 0.1)

    def status(self) -> List[Tuple[str, str]]:
        """Key/value pairs for the diagnostics message."""
        kin = self.kinematics
        kv = [('model', self.model),
              ('kinematics_source', self.source), ('converged', str(self.converged).lower()),
              ('iterations', str(self.iterations)), ('option', str(self.option)),
              ('e_model', self.e_model), ('coefficients', self.case),
              ('k', repr(self.k)), ('h0_over_c', repr(kin.h0 / self.scale.chord)),
              ('h0_m', repr(kin.h0)), ('frequency_hz', repr(kin.frequency)),
              ('theta_m_rad', repr(kin.theta_m)), ('theta0_rad', repr(kin.theta0)),
              ('phi_rad', repr(kin.phi)), ('u_inf_mps', repr(self.scale.u_inf)),
              ('in_envelope', str(self.in_envelope).lower()),
              ('near_thesis_kinematics', str(self.near_thesis_kinematics).lower()),
              ('mean_force_x_n', repr(self.mean_force_x)),
              ('mean_force_z_n', repr(self.mean_force_z)),
              ('processing_time_ms', f'{self.processing_time * 1e3:.3f}'),
              ('stamp_ns', str(self.stamp_ns))]
        if self.cl0 is not None:
            kv.append(('cl0', repr(self.cl0)))
        if self.vortex:
            kv.append(('vortex_table', self.vortex))
        if self.identification is not None:
            ident = self.identification
            kv += [('identification_valid', str(ident.valid).lower()),
                   ('identification_rms', repr(ident.residual_rms)),
                   ('identification_samples', str(ident.n_samples))]
        if self.error:
            kv.append(('error', self.error))
        return kv


def fault_key(upd: ModelUpdate) -> str:
    """Key of a failed or degraded update's fault: its kind, so kinds do not mask each other.

    ``model.<ExceptionName>`` for a failed update, ``identification.<quantity>`` for a
    rejected identification (e.g. ``identification.residual_rms``).
    """
    if upd.state is None:
        m = re.search(r'(\w+Error)', upd.error)
        return 'model.' + m.group(1) if m else 'model'
    words = upd.error.split(' ')
    return 'identification.' + (words[1] if len(words) > 1 and words[0] == 'identification:'
                                else 'error')


def extrapolation_message(upd: ModelUpdate) -> str:
    """Which of k, h0/c, θ0 of ``upd`` lie outside the thesis's database, with the range."""
    kin, lo, hi = upd.kinematics, 1.0 - EXTRAPOLATION, 1.0 + EXTRAPOLATION
    parts = []
    for name, value, ref in (('k', upd.k, THESIS_K),
                             ('h0/c', kin.h0 / upd.scale.chord, THESIS_H0),
                             ('theta0', kin.theta0, math.radians(THESIS_THETA0_DEG))):
        if not lo <= value / ref <= hi:
            parts.append(f'{name} = {value:.6g} is outside the thesis database: allowed '
                         f'[{lo * ref:.6g}, {hi * ref:.6g}]')
    return '; '.join(parts) + f' ({upd.source} kinematics): NPAM extrapolates, estimate untested'


def select_coefficients(config: EstimatorConfig,
                        kin: KinematicsSI) -> Tuple[Coefficients, str]:
    """Coefficients per ``coefficient_source`` and a label naming them."""
    if config.coefficient_source == 'explicit':
        return config.explicit_coefficients(), 'explicit'
    if config.coefficient_source == 'table':
        case = nearest_case(kin.theta_m, kin.phi)
        return case.coefficients, f'table:{case.name}'
    return thesis_case(config.case).coefficients, f'case:{config.case}'


EXTENDED_GRID = 256
"""Samples per period of the extended model's induced-velocity iteration in an update."""


class ExtendedSampler:
    """Per-sample force of the extended model (the hot path of ``model = extended``).

    Inputs per sample in model units: ``ĥ = h/c``, ``ḣ/U∞``, θ [rad],
    ``θ̇ c/U∞``.  The accelerations the added-mass force needs come from the
    identified harmonic kinematics, ``ḧ = −k²(ĥ − ĥ_off)`` and
    ``θ̈ = −k²(θ − θm)`` (:func:`npam_ros.unsteady.harmonic_accelerations`,
    inlined): no delay and no differentiation noise; exact for the
    thesis's motion (eqs. 2.32, 3.1), wrong in proportion to any other
    harmonic in the motion.  The Wagner lag (Jones' filter) runs at the
    identified sample interval and carries over from one update to the next
    (:meth:`inherit`); the first one starts on the period-mean circulation
    (:meth:`~npam_ros.unsteady.ExtendedModel.mean_circulation`), so its slow
    pole (≈ 2.5 periods) has no start-up transient of the mean.
    """

    __slots__ = ('state', 'k2', 'h_off', 'theta_m')

    def __init__(self, state: ExtendedState, k: float, h_off: float, theta_m: float,
                 circulation: float = 0.0):
        """``k`` reduced frequency [t̂ units], ``h_off`` = ĥ offset, ``theta_m`` [rad];
        the lag starts on ``circulation`` (Γ̂)."""
        self.state = state
        self.k2 = k * k
        self.h_off = h_off
        self.theta_m = theta_m
        state.reset(circulation)

    def force_sample(self, h: float, hdot: float, theta: float,
                     thetadot: float) -> Tuple[float, float]:
        """``(F̂x, F̂z)`` of one sample (model frame, nondimensional)."""
        k2 = self.k2
        return self.state.force_scalar(hdot, -k2 * (h - self.h_off), theta, thetadot,
                                       -k2 * (theta - self.theta_m))

    def inherit(self, other) -> None:
        """Continue the Wagner-lag states of the previous update's sampler."""
        if isinstance(other, ExtendedSampler):
            self.state.x1, self.state.x2 = other.state.x1, other.state.x2


def _extended(config: EstimatorConfig, kin_hat, means, identification, scale: Scale,
              sample_dt: float):
    """The extended model's update: induced velocity (eq. 2.76) and the sampler."""
    model = replace(config.extended_model(), pivot=config.pivot)  # this wing's pitch axis
    res = model.predict(kin_hat, n=EXTENDED_GRID, mean_forces=means, tol=config.tolerance,
                        max_iter=config.max_iterations)
    h_off = (identification.h_offset / scale.chord
             if identification is not None and identification.valid else 0.0)
    state = model.state(res.induced, sample_dt / scale.time_unit, kin_hat.beta)
    # the lag starts on its settled mean, not a transient
    gamma = (model.mean_circulation(kin_hat, res.induced) if model.terms.wagner != 'none'
             else 0.0)
    return res, ExtendedSampler(state, kin_hat.k, h_off, kin_hat.theta_m, gamma)


def compute_update(config: EstimatorConfig, kin: KinematicsSI, source: str = 'nominal',
                   u_inf: Optional[float] = None,
                   identification: Optional[Identification] = None,
                   stamp_ns: int = 0, sample_dt: float = NOMINAL_SAMPLE_DT) -> ModelUpdate:
    """Run one model update; never raises for model failures (``error`` is set instead).

    ``u_inf`` overrides the parameter U∞ (e.g. from the topic).  Option 1's
    input means are the ``mean_force_*`` parameters [N, wing frame], made
    nondimensional with ``ρ U∞² c b`` and turned to the model frame.
    ``model = npam``: :func:`npam_ros.force_model.predict` with the
    constants of ``coefficient_source``; ``model = extended``: the extended
    model of ``extended_file`` (:meth:`npam_ros.unsteady.ExtendedModel.predict`,
    Option 1 = induced velocity from the input means, Option 2 = its
    self-consistent fixed point) whose Wagner lag runs at ``sample_dt`` [s].
    """
    t_start = time.perf_counter()
    scale = config.scale if u_inf is None else replace(config.scale, u_inf=u_inf)
    coeffs, label = config.explicit_coefficients(), 'explicit'
    common = dict(source=source, kinematics=kin, scale=scale, option=config.option,
                  e_model=config.e_model, in_envelope=in_validity_envelope(kin.theta_m,
                                                                           kin.phi),
                  identification=identification, stamp_ns=stamp_ns, model=config.model)
    try:
        kin_hat = kin.to_hat(scale)
        means = None
        if config.option == 1:
            means = (-config.mean_force_x / scale.force_unit,
                     config.mean_force_z / scale.force_unit)
        table = None
        if config.model in ('extended', 'vortex'):
            label = 'extended:' + (config.extended_file or 'shipped')
            res, state = _extended(config, kin_hat, means, identification, scale, sample_dt)
            cl0 = None
            if config.model == 'vortex':
                label = 'vortex:' + (config.vortex_file or 'shipped') + '+' + label
                re = scale.u_inf * scale.chord / config.kinematic_viscosity
                # the sampler's own model (this wing's pivot)
                table = (table_key(kin_hat, re), state.state.model, config.vortex_params(),
                         means)
        else:
            coeffs, label = select_coefficients(config, kin)
            res = predict(kin_hat, coeffs, option=config.option, e_model=config.e_model,
                          mean_forces=means, n=64, tol=config.tolerance,
                          max_iter=config.max_iterations)
            state, cl0 = res.state, res.cl0
    except ValueError as exc:
        return ModelUpdate(state=None, case=label, converged=False, iterations=0,
                           mean_force_x=math.nan, mean_force_z=math.nan,
                           processing_time=time.perf_counter() - t_start,
                           error=f'{type(exc).__name__}: {exc}', **common)
    fx, _, fz = to_wing_frame(res.mean_fx * scale.force_unit, res.mean_fz * scale.force_unit)
    return ModelUpdate(state=state, case=label, converged=res.converged,
                       iterations=res.iterations, mean_force_x=fx, mean_force_z=fz,
                       processing_time=time.perf_counter() - t_start, cl0=cl0, table=table,
                       vortex='pending' if table else '', **common)


def identify_and_update(config: EstimatorConfig, window: np.ndarray, stamp_ns: int,
                        u_inf: Optional[float], fallback: KinematicsSI) -> ModelUpdate:
    """Identify the kinematics of ``window`` (rows t_ns, h, ḣ, θ, θ̇) and update.

    An invalid identification keeps ``fallback`` kinematics (source
    ``'previous'``) and records the reason as the update's error.
    """
    t_start = time.perf_counter()
    t = (window[:, 0] - window[0, 0]) * 1e-9
    sample_dt = float(np.median(np.diff(t))) if t.size > 1 else NOMINAL_SAMPLE_DT
    sample_dt = sample_dt if sample_dt > 0.0 else NOMINAL_SAMPLE_DT
    reason = ''
    try:
        ident = identify_period(t, window[:, 1], window[:, 2], window[:, 3], window[:, 4],
                                beta=config.beta, max_rel_rms=config.max_rel_rms)
    except ValueError as exc:
        ident, reason = None, str(exc)
    if ident is not None and ident.valid:
        upd = compute_update(config, ident.kinematics, 'identified', u_inf, ident, stamp_ns,
                             sample_dt)
    else:
        reason = reason or ident.reason
        upd = compute_update(config, fallback, 'previous', u_inf, ident, stamp_ns, sample_dt)
        upd = replace(upd, error=('identification: ' + reason + (
            '; ' + upd.error if upd.error else '')))
    return replace(upd, processing_time=time.perf_counter() - t_start)


# --------------------------------------------------------------------------- core


@dataclass(frozen=True)
class SampleForce:
    """The wrench of one paired sample, wing frame, N."""

    stamp_ns: int
    force: Tuple[float, float, float]


@dataclass(frozen=True)
class StrokeMean:
    """Mean wing-frame force [N] over one complete stroke ending at ``stamp_ns``."""

    stamp_ns: int
    force: Tuple[float, float, float]
    samples: int
    index: int


@dataclass(frozen=True)
class UpdateApplied:
    """A model update took effect at the sample with stamp ``stamp_ns``."""

    stamp_ns: int
    update: ModelUpdate


@dataclass(frozen=True)
class Fault:
    """A rejected input or a failed step; ``message`` names field, value and range."""

    key: str
    message: str
    level: str = 'WARN'


Event = Union[SampleForce, StrokeMean, UpdateApplied, Fault]


def _done(value) -> Future:
    fut: Future = Future()
    fut.set_result(value)
    return fut


def _call_inline(fn: Callable, *args) -> Future:
    return _done(fn(*args))


class EstimatorCore:
    """Stream-to-estimate pipeline of the estimator node (no ROS).

    Feed samples with :meth:`add_plunge`, :meth:`add_pitch` (or
    :meth:`add_joints`); each returns the list of events to publish, in order.
    ``submit(fn, *args) -> Future`` runs stroke updates (default inline; the
    node passes a thread pool's ``submit``).  ``history`` keeps the last
    updates with the stamp they took effect at.
    """

    def __init__(self, config: EstimatorConfig = EstimatorConfig(),
                 submit: Callable[..., Future] = _call_inline,
                 clock: Callable[[], float] = time.monotonic,
                 table_submit: Optional[Callable[..., Future]] = None):
        """Validate ``config`` and compute the nominal update.

        ``table_submit`` runs the vortex model's tables (``model = vortex``;
        default: ``submit``); the node gives them a worker of their own.
        """
        self.config = config.validate()
        self._submit = submit
        self._table_submit = table_submit or submit
        self._tables: Dict[tuple, Union[VortexTable, str]] = {}
        self._table_pending: Optional[Tuple[tuple, Future]] = None
        self._clock = clock
        self.pairer = Pairer(int(round(config.pairing_tolerance * 1e9)))
        self.detector = StrokeDetector(config.reversal_hysteresis)
        self._strokes: Deque[List[Tuple[int, float, float, float, float]]] = deque(maxlen=2)
        self._current: List[Tuple[int, float, float, float, float]] = []
        self._sum = [0.0, 0.0]
        self.strokes = 0
        self.late_updates = 0
        self._last_stamp: Optional[int] = None
        self._prev_stamp: Dict[str, Optional[int]] = {'plunge': None, 'pitch': None}
        self._sample_dt: Dict[str, Optional[float]] = {'plunge': None, 'pitch': None}
        self.lost: Dict[str, int] = {'plunge': 0, 'pitch': 0}
        self._silent: Dict[str, bool] = {'plunge': False, 'pitch': False}
        self._stroke_forces = 0
        self._no_reversal_warned = False
        self._unpaired_seen = 0
        self.u_inf_topic: Optional[Tuple[float, float]] = None  # (value, receipt time)
        self._pending: Optional[Tuple[int, Future]] = None
        self.update = compute_update(self.config, self.config.nominal_kinematics, 'nominal')
        early: List[Event] = []
        if self.update.state is not None and self.update.table is not None:
            self.update = self._with_table(self.update, 0, early)
        self._active = self.update if self.update.state is not None else None
        self.history: Deque[Tuple[int, ModelUpdate]] = deque([(0, self.update)], maxlen=1000)
        self.startup_events: List[Event] = [UpdateApplied(0, self.update)] + early
        if self._active is None:
            self.startup_events.append(
                Fault('model', f'nominal update failed: {self.update.error}', 'ERROR'))

    # ------------------------------------------------------------------ configuration
    @property
    def active(self) -> Optional[ModelUpdate]:
        """The update in use for per-sample forces (``None`` before any succeeded)."""
        return self._active

    def set_config(self, config: EstimatorConfig) -> List[Event]:
        """Adopt a validated configuration; recompute the update at once."""
        config = config.validate()
        old = self.config
        self.config = config
        if config.pairing_tolerance != old.pairing_tolerance:
            self.pairer.tolerance_ns = int(round(config.pairing_tolerance * 1e9))
        self.detector.hysteresis = config.reversal_hysteresis
        if self._active is not None and self._active.source != 'nominal':
            kin, source = self._active.kinematics, 'reconfigured'
        else:
            kin, source = config.nominal_kinematics, 'nominal'
        upd = compute_update(config, kin, source, self.current_u_inf()[0])
        return self._install(upd, self.history[-1][0] if self.history else 0)

    def set_u_inf(self, value: float) -> List[Event]:
        """A U∞ reading from the topic [m/s]; rejected (Fault) unless finite and > 0."""
        spec = SPECS['u_inf']
        if not (isinstance(value, float) and math.isfinite(value) and value >= spec.low):
            return [Fault('u_inf', f'u_inf (topic) = {value!r} m/s is invalid: allowed '
                          f'{interval(spec.low, None)} m/s; keeping the previous value')]
        self.u_inf_topic = (value, self._clock())
        return []

    def current_u_inf(self) -> Tuple[float, str]:
        """U∞ [m/s] to use for the next update and where it came from."""
        cfg = self.config
        if cfg.u_inf_source == 'topic':
            if self.u_inf_topic is not None and \
                    self._clock() - self.u_inf_topic[1] <= cfg.u_inf_timeout:
                return self.u_inf_topic[0], 'topic'
            return cfg.u_inf, 'parameter (u_inf topic silent)'
        return cfg.u_inf, 'parameter'

    # ------------------------------------------------------------------ inputs
    def _check(self, joint: str, position, velocity) -> Optional[Fault]:
        for fname, v in (('position', position), ('velocity', velocity)):
            if not math.isfinite(v):
                return Fault(f'{joint}.{fname}', f'{joint}.{fname} = {v!r} is invalid: '
                             'allowed a finite number; sample dropped')
        return None

    def add_plunge(self, stamp_ns: int, h: float, hdot: float) -> List[Event]:
        """A plunge sample: stamp [ns], h [m] (up +), ḣ [m/s]."""
        bad = self._check(self.config.plunge_joint, h, hdot)
        if bad:
            return [bad]
        return self._paired(self.pairer.add_plunge(stamp_ns, h, hdot), 'plunge', stamp_ns)

    def add_pitch(self, stamp_ns: int, theta: float, thetadot: float) -> List[Event]:
        """A pitch sample: stamp [ns], θ [rad] (nose up +), θ̇ [rad/s]."""
        bad = self._check(self.config.pitch_joint, theta, thetadot)
        if bad:
            return [bad]
        return self._paired(self.pairer.add_pitch(stamp_ns, theta, thetadot), 'pitch', stamp_ns)

    def add_joints(self, stamp_ns: int, h: float, hdot: float, theta: float,
                   thetadot: float) -> List[Event]:
        """Both joints at one stamp (a ``joint_states`` message)."""
        bad = (self._check(self.config.plunge_joint, h, hdot)
               or self._check(self.config.pitch_joint, theta, thetadot))
        if bad:
            return [bad]
        out = self._paired(self.pairer.add_pitch(stamp_ns, theta, thetadot), 'pitch', stamp_ns)
        return out + self._paired(self.pairer.add_plunge(stamp_ns, h, hdot), 'plunge', stamp_ns)

    def _paired(self, samples: List[PairedSample], stream: str, stamp_ns: int) -> List[Event]:
        out: List[Event] = []
        if self.pairer.last_reset:
            out.append(Fault('stamp.reset', self.pairer.last_reset))
            self.pairer.last_reset = ''
            if self._pending is not None:  # its apply stamp may never come again
                fut, self._pending = self._pending[1], None
                out.extend(self._collect(fut, samples[0].stamp_ns if samples else 0))
            self._reset_strokes()
            self._prev_stamp = {'plunge': None, 'pitch': None}
            self._silent = {'plunge': False, 'pitch': False}
        if self.pairer.last_reject:
            out.append(Fault(f'{stream}.stamp', self.pairer.last_reject + '; sample dropped'))
            self.pairer.last_reject = ''
        else:
            out.extend(self._track(stream, stamp_ns))
        for s in samples:
            out.extend(self._sample(s))
        return out

    def _track(self, stream: str, stamp_ns: int) -> List[Event]:
        """Stamp-based stream health: lost samples (gaps) and a silent other stream."""
        out: List[Event] = []
        prev, self._prev_stamp[stream] = self._prev_stamp[stream], stamp_ns
        if prev is not None and stamp_ns > prev:
            dt, period = stamp_ns - prev, self._sample_dt[stream]
            if period is None:
                self._sample_dt[stream] = float(dt)
            elif dt <= DROPOUT_FACTOR * period:  # the sample period, robust to stamp jitter
                self._sample_dt[stream] = period + (dt - period) / PERIOD_AVERAGING
            elif dt <= MAX_GAP_NS:
                n = max(int(round(dt / period)) - 1, 1)
                self.lost[stream] += n
                out.append(Fault(f'{stream}.dropout', f'{stream} stamp gap = {dt * 1e-6:.6g} ms '
                                 f'is invalid: allowed <= {DROPOUT_FACTOR:g} x the sample period '
                                 f'{period * 1e-6:.6g} ms; {n} sample(s) lost (total '
                                 f'{self.lost[stream]})'))
        self._silent[stream] = False
        other = 'pitch' if stream == 'plunge' else 'plunge'
        last = self._prev_stamp[other]
        steady = prev is not None and 0 < stamp_ns - prev <= SILENT_STREAM_NS  # not a pause
        if steady and last is not None and stamp_ns - last > SILENT_STREAM_NS and \
                not self._silent[other]:
            self._silent[other] = True
            out.append(Fault(f'{other}.silent', f'{other} stream silent: its newest stamp is '
                             f'{(stamp_ns - last) * 1e-9:.6g} s behind the {stream} stamp = '
                             f'{stamp_ns} ns: allowed <= {SILENT_STREAM_NS * 1e-9:g} s; '
                             + ('plunge samples go unpaired' if other == 'pitch' else
                                'no paired samples, no estimates')))
        if self.pairer.unpaired > self._unpaired_seen:
            n = self.pairer.unpaired - self._unpaired_seen
            out.append(Fault('pairing', f'{n} plunge sample(s) unpaired (total '
                             f'{self.pairer.unpaired}): no pitch sample within pairing_tolerance '
                             f'= {self.config.pairing_tolerance:g} s of their stamps, allowed '
                             f'|pitch stamp - plunge stamp| <= {self.config.pairing_tolerance:g} '
                             's; dropped'))
        self._unpaired_seen = self.pairer.unpaired
        return out

    # ------------------------------------------------------------------ per sample
    def _install(self, upd: ModelUpdate, stamp_ns: int) -> List[Event]:
        events: List[Event] = []
        if upd.state is not None and upd.table is not None:
            upd = self._with_table(upd, stamp_ns, events)
        self.update = upd
        self.history.append((stamp_ns, upd))
        events.insert(0, UpdateApplied(stamp_ns, upd))
        if upd.state is not None:
            if isinstance(upd.state, (ExtendedSampler, VortexSampler)) and \
                    self._active is not None:
                upd.state.inherit(getattr(self._active.state, 'base', self._active.state))
            self._active = upd
        if upd.error:
            level = 'ERROR' if upd.state is None else 'WARN'
            keep = ('' if upd.state is not None else '; keeping the previous update'
                    if self._active is not None else
                    '; no update in use: no estimates until one succeeds')
            events.append(Fault(fault_key(upd), upd.error + keep, level))
        if upd.state is not None and not upd.near_thesis_kinematics:
            events.append(Fault('kinematics.extrapolated', extrapolation_message(upd)))
        return events

    # ------------------------------------------------------------------ vortex tables
    def _with_table(self, upd: ModelUpdate, stamp_ns: int, events: List[Event]) -> ModelUpdate:
        """``upd`` with its vortex table if known, else with the table requested."""
        key = upd.table[0]
        if key not in self._tables and (self._table_pending is None
                                        or self._table_pending[0] != key):
            self._table_pending = (key, self._table_submit(compute_table, *upd.table))
        if self._table_pending is not None and self._table_pending[0] == key and \
                self._table_pending[1].done():    # inline: at once
            events.extend(self._store_table())
        table = self._tables.get(key)
        if isinstance(table, VortexTable):
            sc = upd.scale
            state = VortexSampler(upd.state, table, upd.k, upd.kinematics.h0 / sc.chord,
                                  upd.state.h_off)
            return replace(upd, state=state, table=None,
                           vortex=f'applied ({table.n} phases, computed in '
                                  f'{table.seconds:.3g} s)')
        if isinstance(table, str):
            return replace(upd, vortex='failed: ' + table + '; extended model alone')
        return replace(upd, vortex='pending: extended model alone until it is computed')

    def _store_table(self) -> List[Event]:
        """Move the finished table request into the cache; a failure is a Fault."""
        key, fut = self._table_pending
        self._table_pending = None
        try:
            self._tables[key] = fut.result()
            out: List[Event] = []
        except Exception as exc:  # noqa: B902 - e.g. a broken worker process
            self._tables[key] = f'{type(exc).__name__}: {exc}'
            out = [Fault('model.vortex', f'vortex table failed: {self._tables[key]}; '
                         'using the extended model alone for these kinematics', 'ERROR')]
        while len(self._tables) > 16:
            self._tables.pop(next(iter(self._tables)))
        return out

    def wait_for_table(self, timeout: float) -> List[Event]:
        """Wait up to ``timeout`` s for the requested vortex table and apply it (start-up).

        The node calls this once before it subscribes, so that the nominal
        kinematics' table is in use from the first sample; later tables are
        never waited for (:meth:`_poll_table`).
        """
        if self._table_pending is None:
            return []
        try:
            self._table_pending[1].result(timeout=timeout)
        except Exception:  # noqa: B902 - timeout, or a failure _store_table reports
            pass
        stamp = self.history[-1][0] if self.history else 0
        return self._poll_table(stamp)

    def _poll_table(self, stamp_ns: int) -> List[Event]:
        """At a stroke end: apply a table finished since (never waits for one)."""
        if self._table_pending is None or not self._table_pending[1].done():
            return []
        events = self._store_table()
        act = self._active
        if act is not None and act.table is not None:  # waiting for this or a newer table
            events += self._install(act, stamp_ns)
        return events

    def _collect(self, fut: Future, stamp_ns: int) -> List[Event]:
        """Install the result of a submitted update; a crash of it is a Fault."""
        try:
            upd = fut.result()
        except Exception as exc:  # noqa: B902 - e.g. a broken worker process
            return [Fault('model', f'update failed: {type(exc).__name__}: {exc}; keeping the '
                          'previous update', 'ERROR')]
        return self._install(upd, stamp_ns)

    def _sample(self, s: PairedSample) -> List[Event]:
        events: List[Event] = []
        if self._pending is not None and s.stamp_ns >= self._pending[0]:
            fut = self._pending[1]
            self._pending = None
            if not fut.done():  # the sample path waits for it: worth knowing
                self.late_updates += 1
            events.extend(self._collect(fut, s.stamp_ns))
        last, self._last_stamp = self._last_stamp, s.stamp_ns
        if last is not None and s.stamp_ns - last > MAX_GAP_NS and self._current:
            events.append(Fault('stamp.gap', f'paired stamp = {s.stamp_ns} ns jumped forward by '
                                f'{(s.stamp_ns - last) * 1e-9:.6g} s: allowed <= '
                                f'{MAX_GAP_NS * 1e-9:g} s between samples; strokes restarted '
                                '(pause or dropout)'))
            self._reset_strokes()
        act = self._active
        if act is not None:
            sc = act.scale
            if act.model != 'npam':
                fx_hat, fz_hat = act.state.force_sample(s.h / sc.chord, s.hdot / sc.u_inf,
                                                        s.theta, s.thetadot * sc.time_unit)
            else:
                fx_hat, fz_hat = act.state.force_scalar(s.hdot / sc.u_inf, s.theta)
            unit = sc.force_unit
            force = to_wing_frame(fx_hat * unit, fz_hat * unit)
            events.append(SampleForce(s.stamp_ns, force))
            self._sum[0] += force[0]
            self._sum[1] += force[2]
            self._stroke_forces += 1
        # strokes are tracked (and identified) even without an update in use: one may succeed
        self._current.append((s.stamp_ns, s.h, s.hdot, s.theta, s.thetadot))
        if self.detector.update(s.hdot):
            events.extend(self._stroke_end(s.stamp_ns))
        elif len(self._current) > MAX_STROKE_SAMPLES:
            events.append(Fault('stroke', f'stroke length = {len(self._current)} samples is '
                                f'invalid: allowed [1, {MAX_STROKE_SAMPLES}] (no plunge '
                                'reversal); stroke discarded'))
            self._reset_strokes()
        elif not self._no_reversal_warned:
            limit = NO_REVERSAL_PERIODS / self.config.nominal_frequency
            length = (s.stamp_ns - self._current[0][0]) * 1e-9
            if length > limit:
                self._no_reversal_warned = True
                events.append(Fault('stroke.no_reversal', (
                    f'stroke duration = {length:.6g} s without a plunge reversal is invalid: '
                    f'allowed <= {limit:.6g} s ({NO_REVERSAL_PERIODS:g} nominal periods; '
                    f'|hdot| must cross reversal_hysteresis = '
                    f'{self.config.reversal_hysteresis:g} m/s): no plunge motion (h0 -> 0) or '
                    f'a stroke that never reverses; keeping the current update')))
        return events

    def _reset_strokes(self) -> None:
        self._strokes.clear()
        self._current = []
        self._sum = [0.0, 0.0]
        self._stroke_forces = 0
        self._no_reversal_warned = False
        self.detector.reset()
        self.strokes = 0

    def _stroke_end(self, stamp_ns: int) -> List[Event]:
        events: List[Event] = self._poll_table(stamp_ns)
        stroke, n = self._current, len(self._current)
        self.strokes += 1
        if self.strokes > 1:  # the first "stroke" starts mid-way: not a complete one
            if self._stroke_forces == n:  # a mean only over a stroke estimated throughout
                events.append(StrokeMean(stamp_ns, (self._sum[0] / n, 0.0, self._sum[1] / n),
                                         n, self.strokes - 1))
            self._strokes.append(stroke)
        self._current = []
        self._sum = [0.0, 0.0]
        self._stroke_forces = 0
        self._no_reversal_warned = False
        if len(self._strokes) == 2:
            if self._pending is not None:  # the previous stroke's update takes effect now
                if not self._pending[1].done():
                    self.late_updates += 1
                events.extend(self._collect(self._pending[1], stamp_ns))
                self._pending = None
            window = stroke_window(self._strokes[0] + self._strokes[1])
            fallback = (self._active.kinematics if self._active is not None
                        else self.config.nominal_kinematics)
            fut = self._submit(identify_and_update, self.config, window, stamp_ns,
                               self.current_u_inf()[0] if self.config.u_inf_source == 'topic'
                               else None, fallback)
            if self.config.update_at == 'delay':
                delay = max(int(round(self.config.update_delay * 1e9)), 1)
                self._pending = (stamp_ns + delay, fut)
            else:                          # at the next stroke end (above), never per sample
                self._pending = (_NEVER, fut)
        return events


def stroke_window(rows: Sequence[Tuple[int, float, float, float, float]]) -> np.ndarray:
    """Rows ``(stamp_ns, h, ḣ, θ, θ̇)`` as an ``(n, 5)`` float array, stamps from the first.

    The stamps are made relative in int64 before the conversion to float, so
    no nanosecond is lost to the float's 53-bit mantissa (absolute stamps are
    ~1.7e18 ns).  Column by column: half the time of ``np.array(rows)`` on the
    sample thread at a stroke end (≈ 60 against 110 µs for 540 rows).
    """
    stamps, h, hdot, theta, thetadot = zip(*rows)
    window = np.empty((len(rows), 5))
    window[:, 0] = np.array(stamps, dtype=np.int64) - stamps[0]
    window[:, 1] = h
    window[:, 2] = hdot
    window[:, 3] = theta
    window[:, 4] = thetadot
    return window


def joint_values(names, positions, velocities, joint: str, topic: str) -> Tuple[float, float]:
    """``(position, velocity)`` of ``joint`` in a JointState's arrays.

    Raises ValueError naming the topic, field, value and what is allowed when
    the joint is missing or ``position`` / ``velocity`` do not have one entry
    per name.
    """
    try:
        i = list(names).index(joint)
    except ValueError:
        raise ValueError(f'{topic}.name = {list(names)!r} is invalid: allowed a list '
                         f'containing {joint!r} (the configured joint name)') from None
    for fname, arr in (('position', positions), ('velocity', velocities)):
        if len(arr) != len(names):  # sensor_msgs/JointState: one entry per name
            raise ValueError(f'{topic}.{fname} length = {len(arr)} is invalid: allowed '
                             f'len(name) = {len(names)} entries (joint {joint!r} at {i})')
    return float(positions[i]), float(velocities[i])


@dataclass(frozen=True)
class OfflineRun:
    """What the estimator node would publish for a sample stream (see :func:`run_offline`).

    ``stamps_ns`` / ``forces`` [N, wing frame, one row per ``wrench``],
    ``strokes`` (``stroke_wrench``), ``updates`` (each applied update), and
    ``faults`` — in publication order.
    """

    stamps_ns: np.ndarray
    forces: np.ndarray
    strokes: List[StrokeMean]
    updates: List[UpdateApplied]
    faults: List[Fault]


def run_offline(config: EstimatorConfig, samples) -> OfflineRun:
    """Feed ``samples`` through an :class:`EstimatorCore` as the node would.

    ``samples`` yields ``(joint, stamp_ns, position, velocity)`` in arrival
    order, ``joint`` being ``'plunge'`` or ``'pitch'`` — e.g. the state
    messages of a bag in log order.  With the node's parameters this is the
    exact offline reference of its ``wrench`` output (updates are applied at
    stamps, not wall-clock times), e.g. for bag-replay tests.
    """
    core = EstimatorCore(config)
    events: List[Event] = list(core.startup_events)
    add = {'plunge': core.add_plunge, 'pitch': core.add_pitch}
    for joint, stamp, pos, vel in samples:
        try:
            events += add[joint](int(stamp), float(pos), float(vel))
        except KeyError:
            raise ValueError(f"joint = {joint!r} is invalid: allowed 'plunge' or "
                             "'pitch'") from None
    forces = [e for e in events if isinstance(e, SampleForce)]
    return OfflineRun(np.array([e.stamp_ns for e in forces], dtype=np.int64),
                      np.array([e.force for e in forces], dtype=float).reshape(-1, 3),
                      [e for e in events if isinstance(e, StrokeMean)],
                      [e for e in events if isinstance(e, UpdateApplied)],
                      [e for e in events if isinstance(e, Fault)])


def parameter_table() -> List[str]:
    """The Markdown table of :data:`PARAMETERS` (docs/ros_interface.md embeds it verbatim)."""
    lines = ['| parameter | default | unit | allowed | runtime | meaning |',
             '|---|---|---|---|---|---|']
    for p in PARAMETERS:
        d = p.default
        default = (str(d).lower() if isinstance(d, bool) else f'`{d}`' if isinstance(d, str)
                   and d else "`''`" if isinstance(d, str) else f'{d:.6g}'
                   if isinstance(d, float) and abs(d) >= 1e-3 else f'{d:.11g}'
                   if isinstance(d, float) else str(d))
        if p.name == 'case':
            allowed = ('a thesis case name (`0000` … `2005`; an integer is read as a '
                       '4-digit name)')
        elif p.choices is not None:
            allowed = ' \\| '.join(p.choices)
        elif isinstance(d, bool):
            allowed = 'true \\| false'
        elif p.low is not None or p.high is not None:
            allowed = interval(p.low, p.high)
        else:
            allowed = 'non-empty string' if p.name == 'frame_id' else 'string'
        runtime = 'no (start-up)' if p.read_only else 'yes'
        lines.append(f'| `{p.name}` | {default} | {p.unit or "–"} | {allowed} | {runtime} | '
                     f'{p.description.replace("|", chr(92) + "|")} |')
    return lines
