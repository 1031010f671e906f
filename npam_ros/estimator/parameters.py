"""The estimator's parameters, defined once: the spec table and the configuration built from it.

* :data:`PARAMETERS` — every declared parameter with its default (the values
  of ``config/estimator.yaml``, which :func:`params_yaml` writes), unit,
  range or choices, and whether it may change at runtime.
* :class:`EstimatorConfig` — a frozen dataclass whose fields are generated
  from :data:`PARAMETERS` (same names, types and defaults), with the
  cross-field checks (:meth:`EstimatorConfig.validate`).
* :func:`check_parameter` gives the reason a value is rejected, always as
  ``"<name> = <value> is invalid: allowed <range>"``; the typed
  :class:`ParameterError` carries the parameter's name.

All values SI, angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, make_dataclass, replace
import difflib
import math
import textwrap
from typing import Any, Dict, List, Optional, Tuple

from npam_ros.core.units import KinematicsSI, Scale
from npam_ros.core.validation import interval, InvalidValue
from npam_ros.models.cases import CASE_NAMES, thesis_case
from npam_ros.models.coefficients import Coefficients, E_MODELS
from npam_ros.models.constants import load_extended_fresh, load_vortex_fresh, \
    load_vortex_moment_fresh, load_vortex_pitch_gain_fresh
from npam_ros.models.moment import MomentLaw
from npam_ros.models.unsteady import ExtendedModel
from npam_ros.models.vortex import VortexParams

COEFFICIENT_SOURCES = ('case', 'explicit', 'table')
MODELS = ('npam', 'extended', 'vortex')
U_INF_SOURCES = ('parameter', 'topic')
RELIABILITIES = ('best_effort', 'reliable')
UPDATE_WORKERS = ('process', 'thread', 'inline')
UPDATE_AT = ('next_stroke', 'delay')
VORTEX_PATHS = ('table', 'march')
ACCELERATIONS = ('harmonic', 'causal')


@dataclass(frozen=True)
class Envelope:
    """Largest plausible magnitudes (``EstimatorConfig.envelope``).

    ``plunge`` [m], ``plunge_rate`` [m/s], ``pitch`` [rad], ``pitch_rate``
    [rad/s] of a sample, ``force`` [N] and ``torque`` [N m] of the wrench.
    """

    plunge: float
    plunge_rate: float
    pitch: float
    pitch_rate: float
    force: float
    torque: float


class ParameterError(InvalidValue):
    """A parameter value (or a set of them) the estimator rejects; ``field`` is its name."""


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

    def summary(self) -> str:
        """The description up to its first ``:``, ``;`` or ``, `` outside parentheses."""
        depth, text = 0, self.description
        for i, ch in enumerate(text):
            depth += (ch == '(') - (ch == ')')
            if depth == 0 and (ch in ':;' or text.startswith(', ', i)):
                return text[:i]
        return text


_C1003 = thesis_case('1003').coefficients

PARAMETERS: Tuple[ParamSpec, ...] = (
    ParamSpec('chord', 0.03, 'airfoil chord c', 1e-6, 100.0, unit='m'),
    ParamSpec('span', 0.1, 'span b the force is reported for', 1e-6, 1000.0, unit='m'),
    ParamSpec('pivot', 0.25, 'pitch axis (fraction of chord from the leading edge); '
              'NPAM forces do not depend on it, the extended model\'s added-mass and '
              'rotational terms do; the torque is the pitching moment about it', 0.0, 1.0),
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
              'the discrete-vortex model of vortex_file: time-marched on the measured states '
              'or a periodic correction per identified motion, see vortex_path)',
              choices=MODELS),
    ParamSpec('option', 2, 'induced velocity from: 1 (the mean_force_* inputs) or 2 (the '
              'self-consistent iteration); NPAM Option 1/2 with model npam', 1, 2),
    ParamSpec('extended_file', '', 'extended-model file (JSON, npam_ros.models.constants); '
              "'' = the shipped fit on our OpenFOAM cases"),
    ParamSpec('vortex_file', '', 'vortex-model parameters (JSON, npam_ros.models.constants); '
              "'' = the shipped choice on our OpenFOAM cases (model vortex)"),
    ParamSpec('vortex_path', 'march', 'how model vortex runs onboard: table (the periodic '
              'correction of the identified harmonic motion, computed in the background, '
              'added at the plunge phase) | march (the vortex model time-marched on the '
              'measured states: no periodic assumption, follows a motion that changes every '
              'stroke)', choices=VORTEX_PATHS),
    ParamSpec('march_far_wake', 8.0, 'vortex_path march: chords downstream beyond which '
              'vortices are frozen (they keep circulation and impulse and move with U_inf): '
              'bounds the wake and the cost per step', 1.0, 100.0),
    ParamSpec('march_merge_distance', 0.5, 'vortex_path march: D [chords] of the wake\'s '
              'amalgamation: successive same-sign vortices of one edge more than 1 + D '
              'chords downstream merge (circulation and impulse kept) while they stand for '
              'at most 1 + floor((x - 1)/D) shed vortices; 0 = no merging', 0.0, 100.0),
    ParamSpec('march_steps_per_period', 125, 'vortex_path march: model steps per period of '
              'the identified motion (a step at the first sample at or after each time of the '
              'schedule t0 + j T/steps: whole sample intervals, on average T/steps; with '
              'samples sparser than the steps, each step at its own time on the state '
              'interpolated between the two samples)', 16, 1000),
    ParamSpec('march_window', 4, 'vortex_path march: steps over which the marched '
              'correction (vortex - extended force) is averaged, newest last (a causal '
              'moving mean: the point-vortex wake\'s scatter averaged, the extended model\'s '
              'fast part kept); 1 = the newest step alone', 1, 20),
    ParamSpec('march_periods', 5, 'vortex_path march: periods over which the marched '
              'vortex force is averaged at the same phase while the motion repeats (the '
              'point-vortex wake\'s scatter from period to period averaged, as the periodic '
              'table does); a period whose motion differs by more than '
              'march_repeat_tolerance, and the first period after a start, are not used; '
              '1 = the newest period alone', 1, 8),
    ParamSpec('march_repeat_tolerance', 0.02, 'vortex_path march, march_periods > 1: the '
              'largest difference between the motion now and one period before, as a '
              'fraction of its amplitude in each of h, hdot, theta, thetadot, for which the '
              'earlier period is averaged in', 1e-6, 1.0),
    ParamSpec('accelerations', 'harmonic', 'plunge and pitch accelerations of the extended '
              'model\'s added mass: harmonic (from the identified motion: no delay, exact '
              'for harmonic motion) | causal (backward differences of the measured rates, '
              'smoothed over two samples: any motion)', choices=ACCELERATIONS),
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
    ParamSpec('pairing_max_wait', 0.5, 'longest stretch of plunge stamps a plunge sample waits '
              'for its pitch before it is dropped as unpaired (bounds the memory when the pitch '
              'stream stops); a replay sets it longer than its bag, so that an estimator '
              'starved of CPU pairs every sample it is delivered', 0.001, 60.0, unit='s'),
    ParamSpec('reversal_hysteresis', 0.01, 'plunge-velocity band a reversal must cross '
              '(noise rejection)', 0.0, 100.0, unit='m/s'),
    ParamSpec('update_at', 'next_stroke', 'when a stroke-end update takes effect: '
              'next_stroke (at the following stroke end: the update has a whole stroke to '
              'run) | delay (update_delay after its stroke end); deterministic either way',
              choices=UPDATE_AT),
    ParamSpec('update_delay', 0.05, 'with update_at = delay: stamp delay after a stroke end '
              'at which the new update is applied', 0.0, 10.0, unit='s'),
    ParamSpec('update_timeout', 0.05, 'longest wait of the sample path for an update not '
              'yet computed at its apply point; after it the update is late (a fault), the '
              'update in use goes on and the late one applies when it is computed (a replay '
              'waits the maximum)', 0.0, 30.0, unit='s'),
    ParamSpec('max_rel_rms', 0.1, 'largest normalised residual RMS of a valid '
              'identification', 1e-9, 10.0),
    ParamSpec('plausibility_factor', 20.0, 'the plausibility envelope, in multiples of the '
              'configured scale: a sample with |h| > F max(nominal_h0, chord), |hdot| > F v, '
              '|theta| > pi or |thetadot| > F (2 pi nominal_frequency nominal_theta0 + v / '
              'chord) is rejected, and a wrench beyond F^2 rho v^2 chord span / 2 is not '
              'published (v = u_inf + 2 pi nominal_frequency nominal_h0, the nominal peak air '
              'speed)', 2.0, 1e6),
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
    ParamSpec('health_timeout', 1.0, 'the heartbeat turns WARN when a state stream was '
              'never seen or is silent for longer, ERROR when state arrives but no wrench '
              'was published for longer', 0.01, 3600.0, unit='s'),
    ParamSpec('diagnostics_period', 1.0, 'period of the heartbeat diagnostics', 0.01, 3600.0,
              read_only=True, unit='s'),
)
SPECS: Dict[str, ParamSpec] = {p.name: p for p in PARAMETERS}


def _fmt(value) -> str:
    return repr(value) if isinstance(value, str) else f'{value:.6g}' if isinstance(
        value, float) else str(value)


def normalize_value(name: str, value):
    """A value as the parameter's type wants it.

    ``case`` given as an integer (``-p case:=1003`` parses as one) becomes its
    4-digit name; an integer given for a floating-point parameter becomes that
    float (``-p u_inf:=1``).
    """
    spec = SPECS.get(name)
    if spec is None or isinstance(value, bool) or not isinstance(value, int):
        return value
    if name == 'case':
        return f'{value:04d}'
    if isinstance(spec.default, float):
        return float(value)
    return value


ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
"""Parameters every rclpy node declares itself (not in :data:`PARAMETERS`, still known)."""


def is_known_parameter(name: str) -> bool:
    """Whether the estimator node knows ``name``: its own, rclpy's, or a QoS override."""
    return name in SPECS or name in ROS_PARAMETERS or name.startswith('qos_overrides.')


def closest_parameter(name: str) -> Optional[str]:
    """The known parameter name closest to ``name`` (a misspelling), or ``None``."""
    close = difflib.get_close_matches(name, list(SPECS) + list(ROS_PARAMETERS), n=1,
                                      cutoff=0.6)
    return close[0] if close else None


def unknown_parameter_reason(name: str) -> str:
    """Why ``name`` is refused: not a parameter of the estimator, and the closest name."""
    near = closest_parameter(name)
    return (f'{name} is invalid: not a parameter of the estimator'
            + (f' (did you mean {near}?)' if near else ''))


MAX_STRING = 256
"""Longest string parameter [characters] (a frame or joint name, a file path)."""
NAME_PARAMETERS = ('frame_id', 'plunge_joint', 'pitch_joint')
"""String parameters that are names: non-empty, printable, no spaces."""


def check_parameter(name: str, value) -> Optional[str]:
    """Return ``None`` if ``value`` is allowed for parameter ``name``, else the reason."""
    spec = SPECS.get(name)
    if spec is None:
        return unknown_parameter_reason(name)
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
    if isinstance(value, str) and len(value) > MAX_STRING:
        return (f'{name} = {value[:24]!r}… ({len(value)} characters) is invalid: allowed at '
                f'most {MAX_STRING} characters')
    bad_char = any(not c.isprintable() or c.isspace() for c in value) \
        if isinstance(value, str) else False
    if name in NAME_PARAMETERS and (not value.strip() or bad_char):
        return (f'{name} = {value!r} is invalid: allowed a non-empty name of printable '
                'characters without spaces')
    return None


def check_overrides(values: Dict[str, Any]) -> List[Tuple[str, str]]:
    """``(name, reason)`` of every start-up value the estimator would refuse or ignore.

    ``values`` maps parameter names to the values given at start-up (a
    parameters file and ``-p NAME:=VALUE``, as ROS parsed them).  Unknown
    names (misspellings: the reason names the closest known one), values of
    the wrong type or out of range, and finally the cross-field checks of
    :class:`EstimatorConfig` on the whole set.  Empty: the node takes every
    value as given.
    """
    refused = []
    for name, value in values.items():
        if not is_known_parameter(name):
            refused.append((name, unknown_parameter_reason(name)))
        elif name in SPECS:
            reason = check_parameter(name, value)
            if reason:
                refused.append((name, reason))
    if refused:
        return refused
    try:
        EstimatorConfig().with_values({k: v for k, v in values.items() if k in SPECS})
    except ValueError as exc:
        refused.append((getattr(exc, 'field', None) or '?', str(exc)))
    return refused


class _ConfigMethods:
    """Behaviour of :class:`EstimatorConfig` (its fields come from :data:`PARAMETERS`)."""

    def validate(self) -> 'EstimatorConfig':
        """Raise ValueError with the reason of the first invalid field; return self."""
        for f in fields(self):
            reason = check_parameter(f.name, getattr(self, f.name))
            if reason:
                raise ParameterError(f.name, reason)
        if self.coefficient_source == 'explicit':
            try:
                self.explicit_coefficients()
            except ValueError as exc:
                raise ParameterError(getattr(exc, 'field', 'cl_pos'),
                                     f'explicit coefficients are invalid: {exc}') from None
        if self.model in ('extended', 'vortex') or self.extended_file:  # a file set: checked
            try:
                self.extended_model()
            except ValueError as exc:
                raise ParameterError('extended_file', f'extended_file = {self.extended_file!r} '
                                     f'is invalid: {exc}') from None
        if self.model == 'vortex' or self.vortex_file:
            try:
                self.vortex_params()
                self.vortex_moment_law()
                self.vortex_pitch_gain()
            except ValueError as exc:
                raise ParameterError('vortex_file', f'vortex_file = {self.vortex_file!r} is '
                                     f'invalid: {exc}') from None
        return self

    def vortex_params(self) -> VortexParams:
        """The vortex-model parameters of ``vortex_file`` (ValueError naming the bad field)."""
        return load_vortex_fresh(self.vortex_file)

    def vortex_moment_law(self) -> MomentLaw:
        """The vortex model's moment law of ``vortex_file``; the theory law ``(¼, 0, 1)`` if none.

        The law turns the vortex model's force into its pitching moment
        (:func:`npam_ros.models.unsteady.force_law_moment`); ValueError naming
        the bad field.
        """
        return load_vortex_moment_fresh(self.vortex_file) or MomentLaw()

    def vortex_pitch_gain(self) -> float:
        """The gain of the vortex force's pitch-coupled added mass in ``vortex_file`` (1: theory).

        :func:`npam_ros.models.constants.load_vortex_pitch_gain`; ValueError
        naming the bad field.
        """
        return load_vortex_pitch_gain_fresh(self.vortex_file)

    def extended_model(self) -> ExtendedModel:
        """The extended model of ``extended_file`` (ValueError naming the bad field)."""
        return load_extended_fresh(self.extended_file).model

    def with_values(self, values: Dict[str, Any]) -> 'EstimatorConfig':
        """A validated copy with ``values`` changed (ValueError with the reason)."""
        for k in values:
            if k not in SPECS:
                raise ParameterError(k, unknown_parameter_reason(k))
        clean = {k: normalize_value(k, v) for k, v in values.items()}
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

    @property
    def envelope(self) -> 'Envelope':
        """The plausibility limits of samples and wrenches (see ``plausibility_factor``)."""
        f, v = self.plausibility_factor, self.u_inf + 2.0 * math.pi * self.nominal_frequency \
            * self.nominal_h0
        return Envelope(plunge=f * max(self.nominal_h0, self.chord), plunge_rate=f * v,
                        pitch=math.pi,
                        pitch_rate=f * (2.0 * math.pi * self.nominal_frequency
                                        * self.nominal_theta0 + v / self.chord),
                        force=f * f * 0.5 * self.rho * v * v * self.chord * self.span,
                        torque=f * f * 0.5 * self.rho * v * v * self.chord ** 2 * self.span)

    def explicit_coefficients(self) -> Coefficients:
        """The explicit constants as :class:`Coefficients`."""
        return Coefficients(self.cl_pos, self.cl_neg, self.k1, self.k2, self.cd_pos,
                            self.cd_neg)


EstimatorConfig = make_dataclass(
    'EstimatorConfig', [(p.name, type(p.default), field(default=p.default)) for p in PARAMETERS],
    bases=(_ConfigMethods,), frozen=True)
EstimatorConfig.__module__ = __name__
EstimatorConfig.__doc__ = (
    """All parameters of the estimator (SI units, angles in rad); one field per :data:`PARAMETERS`
    entry, same name, type and default.""")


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
            allowed = (f'name, ≤ {MAX_STRING} characters' if p.name in NAME_PARAMETERS
                       else f'string, ≤ {MAX_STRING} characters')
        runtime = 'no (start-up)' if p.read_only else 'yes'
        lines.append(f'| `{p.name}` | {default} | {p.unit or "–"} | {allowed} | {runtime} | '
                     f'{p.description.replace("|", chr(92) + "|")} |')
    return lines


PARAMS_FILE_HEADER = '''\
# npam_ros estimator defaults: the physical scale of the bundled bags.
#
# 30 mm chord, 0.1 m span, U_inf = 0.5 m/s in air (rho = 1.2 kg/m^3,
# nu = 1.5e-5 m^2/s): Re = U c / nu = 1000.  Nominal motion = thesis case 1003
# (theta_m = 10 deg, theta0 = 30 deg, phi = 90 deg) with h0/c = 1 (h0 = 0.03 m)
# and k = 1.41 -> f = k U / (2 pi c) = 3.740 Hz.
#
# Units: lengths m, speeds m/s, angles rad, times s, forces N.  The node loads
# this file when started without --params-file (installed copy:
# share/npam_ros/config/estimator.yaml).  Generated from the parameter table
# (npam_ros/estimator/parameters.py: PARAMETERS) by `npam params-file`: every
# value is the built-in default.  "/**" matches any node name.
'''


def _yaml_value(value) -> str:
    """The YAML text of a default that YAML (1.1, as ROS 2 reads it) types back the same."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value) if value == '' or value.isdigit() else value
    text = repr(value)
    if isinstance(value, float) and 'e' in text and '.' not in text:
        text = text.replace('e', '.0e')      # 1e-08 -> 1.0e-08 (YAML 1.1 needs the dot)
    return text


def params_yaml() -> str:
    """``config/estimator.yaml``: every parameter with its default, unit and meaning.

    A ROS 2 parameters file (``/**: ros__parameters:``); a test holds the
    shipped file equal to this text.
    """
    lines = [PARAMS_FILE_HEADER.rstrip('\n'), '/**:', '  ros__parameters:']
    for p in PARAMETERS:
        unit = f' [{p.unit}]' if p.unit else ''
        runtime = '' if not p.read_only else ' (start-up only)'
        lines += textwrap.wrap(f'{p.description}{unit}{runtime}', 95,
                               initial_indent='    # ', subsequent_indent='    #   ')
        lines.append(f'    {p.name}: {_yaml_value(p.default)}')
    return '\n'.join(lines) + '\n'
