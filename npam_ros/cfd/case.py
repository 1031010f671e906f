"""OpenFOAM (v1912) case writer for plunging-and-pitching symmetric NACA 4-digit sections.

The 18 cases of the thesis's table 3.1 (:data:`CASES`), off-grid and
calibration runs (:data:`OFF_GRID`, :data:`CALIBRATION`) and maneuvers
(:data:`MANEUVERS`, motions that change in the middle of the run); the motion
table OpenFOAM reads is generated from any motion of :mod:`npam_ros.core.motion`.

Frames and signs
----------------
* Our frame: x downstream, z up, pitch θ nose-up positive (npam_ros.core.kinematics).
* Simulation plane: OpenFOAM x = our x, OpenFOAM y = our z (up); OpenFOAM z is
  the empty (span) direction.  So ``F̂z = F_y(OpenFOAM) / (ρ U² c span)``.
* A nose-up pitch raises the leading edge (at x = 0) and lowers the trailing
  edge (at x = c): in the OpenFOAM x-y plane seen from +z this is clockwise,
  i.e. a rotation about +z by ``-θ``.  The mesh is written already pitched
  to the initial pose θ(0) (h(0) = 0), and the motion table holds the
  rotation relative to it, ``(0, 0, -(θ(t) - θ(0)))`` in degrees.
* The table translation is the displacement of the pivot (``CofG``) from its
  rest position ``(x_p, 0, 0)``: ``(ĥ(t) − ĥ(0)) (sin β, cos β, 0)`` (ĥ(0) = 0
  for every harmonic motion and ramp); OpenFOAM maps a mesh point by
  ``x' = R(x - CofG) + CofG + d(t)``.

Nondimensionalisation: c = U∞ = ρ = 1, ν = 1 / Re (1e-3 for the database's
Re = 1000), so OpenFOAM time is t̂ and forces per unit span are F̂.  The
section is the NACA 0012 unless a configuration gives another t/c
(:attr:`CaseConfig.thickness`); Re enters through ν only
(:attr:`CaseConfig.reynolds`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
from typing import Dict, Optional, Tuple

import numpy as np

from npam_ros.core.kinematics import Kinematics
from npam_ros.core.motion import Motion, Ramp, Setting, check_motion, end_of
from npam_ros.core.section import check_thickness, SECTION_THICKNESS
from npam_ros.core.validation import check_range, InvalidValue
from npam_ros.cfd.mesh import LEVELS, MeshLevel, build_polymesh, write_polymesh

#: The 18 cases of the thesis's table 3.1: name -> (θm [deg], φ [deg]).
CASES: Dict[str, Tuple[float, float]] = {
    f'{tm:d}00{j:d}': (float(tm * 10), float(phi))
    for tm in (0, 1, 2) for j, phi in enumerate((30, 50, 70, 90, 110, 130))
}

#: Fixed parameters of the database (thesis section 3.2.1).
H0 = 1.0          # plunge semi-amplitude h0 / c
K_RED = 1.41      # reduced frequency k
THETA0_DEG = 30.0  # pitch amplitude [deg]
NU = 1e-3         # kinematic viscosity (Re = 1000 with c = U = 1)
REYNOLDS = 1.0 / NU
REYNOLDS_RANGE = (10.0, 1.0e5)
"""Chord Reynolds numbers a configuration may have (laminar 2-D runs; ν = 1/Re)."""


#: Off-grid validation cases (not in the thesis): name -> (h0/c, k, θm, θ0, φ [deg]).
#: Each changes one of the parameters the thesis held fixed, so that a model
#: fitted on the 18-case grid can be tested on kinematics it has not seen.
OFF_GRID: Dict[str, Tuple[float, float, float, float, float]] = {
    '1003-k0.8': (1.0, 0.8, 10.0, 30.0, 90.0),
    '1003-h0.5': (0.5, 1.41, 10.0, 30.0, 90.0),
    '1003-a20': (1.0, 1.41, 10.0, 20.0, 90.0),
}


#: Calibration runs (not flapping): name -> (h0/c, k, θm, θ0, φ [deg]).  ``steady-a0``
#: is the airfoil at rest at zero incidence (a 0.001 c plunge): its drag is the
#: viscous chordwise force the vortex model's friction term stands for;
#: ``steady-a5`` at 5° measures how much of the potential-flow leading-edge
#: suction the section realises at this Reynolds number; ``steady-a20`` and
#: ``steady-a40`` hold it past separation (the chordwise force of a separated
#: thick leading edge, docs/vortex_model.md).
CALIBRATION: Dict[str, Tuple[float, float, float, float, float]] = {
    'steady-a0': (1e-3, 1.41, 0.0, 0.0, 90.0),
    'steady-a5': (1e-3, 1.41, 5.0, 0.0, 90.0),
    'steady-a20': (1e-3, 1.41, 20.0, 0.0, 90.0),
    'steady-a40': (1e-3, 1.41, 40.0, 0.0, 90.0),
}


@dataclass(frozen=True)
class Maneuver:
    """A maneuver of the catalogue: a stroke-aligned :class:`~npam_ros.core.motion.Ramp`.

    Attributes
    ----------
    description : str
        What changes, in words.
    start, end : Setting
        The settings before and after the change (zero amplitudes: at rest).
    strokes_before : float
        Whole strokes (phase ψ/2π) of the start setting before the change.
    strokes_ramp : float
        Strokes the change lasts (C² blend, :meth:`Ramp.stroke_aligned`).
    """

    description: str
    start: Setting
    end: Setting
    strokes_before: float = 2.0
    strokes_ramp: float = 2.0

    @property
    def motion(self) -> Ramp:
        """The ramp: the change starts at stroke ``strokes_before``, ends whole strokes later."""
        return Ramp.stroke_aligned(self.start, self.end, self.strokes_before, self.strokes_ramp)

    @property
    def min_strokes(self) -> float:
        """Fewest strokes a run may have: the change plus one stroke after it."""
        return self.strokes_before + self.strokes_ramp + 1.0


def _setting(h0: float = H0, k: float = K_RED, theta_m: float = 10.0,
             theta0: float = THETA0_DEG, phi: float = 90.0) -> Setting:
    """A setting around case 1003 (angles in degrees)."""
    return Setting.from_degrees(h0=h0, k=k, theta_m_deg=theta_m, theta0_deg=theta0,
                                phi_deg=phi)


#: Maneuvers (not in the thesis): each changes its motion in the middle of the run,
#: around case 1003 (θm 10°, φ 90°, θ0 30°, k 1.41, h0/c 1) and inside the envelope
#: of the grid and the off-grid runs (k 0.8-1.41, h0/c 0.5-1, θm 0-20°); 6 strokes
#: by default: 2 before the change, 2 during it, 2 after (``k-thm-fast``: half a
#: stroke).  The run ends at the first restart write after its last stroke.
MANEUVERS: Dict[str, Maneuver] = {
    'k-down': Maneuver('frequency ramp down, k 1.41 -> 1.10', _setting(), _setting(k=1.10)),
    'k-up': Maneuver('frequency ramp up, k 1.10 -> 1.41', _setting(k=1.10), _setting()),
    'h0-down': Maneuver('amplitude ramp, h0/c 1 -> 0.6', _setting(), _setting(h0=0.6)),
    'thm-down': Maneuver('mean-pitch change, theta_m 10 -> 0 deg (case 1003 -> 0003)',
                         _setting(), _setting(theta_m=0.0)),
    'k-thm-down': Maneuver('combined change, k 1.41 -> 1.10 and theta_m 10 -> 0 deg',
                           _setting(), _setting(k=1.10, theta_m=0.0)),
    'from-rest': Maneuver('start from rest at theta_m 10 deg: h0/c 0 -> 1, theta0 0 -> 30 deg '
                          '(case 1003)', Setting.rest(_setting()), _setting()),
    'k-thm-fast': Maneuver('combined change of k-thm-down within half a stroke',
                           _setting(), _setting(k=1.10, theta_m=0.0), 2.0, 0.5),
}


def _all_names() -> str:
    return (f'allowed {sorted(CASES)}, an off-grid case {sorted(OFF_GRID)} or a calibration '
            f'case {sorted(CALIBRATION)} (harmonic), or a maneuver {sorted(MANEUVERS)}')


def case_motion(case: str) -> Motion:
    """Motion of any named case: a :class:`Kinematics`, or a maneuver's :class:`Ramp`."""
    if case in MANEUVERS:
        return MANEUVERS[case].motion
    return case_kinematics(case)


def case_kinematics(case: str) -> Kinematics:
    """Kinematics of a table-3.1 case name such as ``'1003'``, an off-grid or a calibration one."""
    if case in MANEUVERS:
        raise InvalidValue('case', f'case = {case!r} is invalid: allowed a harmonic case (it is '
                                   'a maneuver: use case_motion)')
    if case in OFF_GRID or case in CALIBRATION:
        h0, k, theta_m, theta0, phi = {**OFF_GRID, **CALIBRATION}[case]
        return Kinematics.from_degrees(h0=h0, k=k, theta_m_deg=theta_m, theta0_deg=theta0,
                                       phi_deg=phi)
    if case not in CASES:
        raise InvalidValue('case', f'case = {case!r} is invalid: {_all_names()}')
    theta_m, phi = CASES[case]
    return Kinematics.from_degrees(h0=H0, k=K_RED, theta_m_deg=theta_m,
                                   theta0_deg=THETA0_DEG, phi_deg=phi)


@dataclass(frozen=True)
class CaseConfig:
    """One simulation: case, mesh level, length and pivot.

    Attributes
    ----------
    case: case name (table 3.1 ``'1003'``, off-grid, calibration, a maneuver), or
        the name of ``motion``'s run.
    level: mesh level name (key of ``mesh.LEVELS``).
    periods: number of motion periods to simulate (strokes, ψ/2π, of a ramp such
        as a maneuver; reference periods T̂ of any other motion).
    pivot: pitch axis position x_p / c along the chord (0.25 = quarter chord).
    steps_per_period: time steps per (reference) period (``None``: the level's default).
    span: mesh thickness in OpenFOAM z [c].
    table_per_period: motion-table rows per period.
    checkpoints_per_period: restart writes per period.
    motion: a motion of one's own (:class:`~npam_ros.core.motion.Motion`, e.g. a
        :class:`~npam_ros.core.motion.TableMotion`) run under the name ``case``;
        None: the named case's motion.
    thickness: t/c of the symmetric NACA 4-digit section (0.12: the NACA 0012).
    reynolds: chord Reynolds number U∞ c / ν (ν = 1 / Re in the case).
    group: sub-directory of the runs root the run directory lives in ('' = the
        root's ``<level>/<run_name>``, as the shipped database); a sweep's name.
    """

    case: str
    level: str = 'L0'
    periods: int = 6
    pivot: float = 0.25
    steps_per_period: Optional[int] = None
    span: float = 0.1
    table_per_period: int = 1000
    checkpoints_per_period: int = 4
    motion: Optional[Motion] = None
    thickness: float = SECTION_THICKNESS
    reynolds: float = REYNOLDS
    group: str = ''

    def __post_init__(self):
        """Resolve the motion; check a maneuver's length; raise InvalidValue naming the field."""
        object.__setattr__(self, 'thickness',
                           check_thickness('thickness (t/c of the section)', self.thickness))
        object.__setattr__(self, 'reynolds',
                           check_range('reynolds (chord Reynolds number)', self.reynolds,
                                       *REYNOLDS_RANGE))
        if self.motion is None:
            object.__setattr__(self, 'motion', case_motion(self.case))
        else:
            check_motion('motion', self.motion)
        if self.case in MANEUVERS and self.periods < MANEUVERS[self.case].min_strokes:
            raise InvalidValue('periods', f'periods = {self.periods} is invalid: allowed >= '
                                          f'{MANEUVERS[self.case].min_strokes:g} for maneuver '
                                          f'{self.case} (the change and a stroke after it)')
        t_max = end_of(self.motion)
        if self.periods * self.period > t_max + 1e-9:
            raise InvalidValue('periods', f'periods = {self.periods} is invalid: allowed <= '
                                          f'{t_max / self.period:.6g} (the motion ends at '
                                          f't_hat = {t_max:.6g})')

    @property
    def mesh_level(self) -> MeshLevel:
        """The :class:`MeshLevel` object."""
        if self.level not in LEVELS:
            raise ValueError(f'level = {self.level!r} is invalid: allowed {sorted(LEVELS)}')
        return LEVELS[self.level]

    @property
    def harmonic(self) -> bool:
        """True for a harmonic motion (the grid, off-grid and calibration cases)."""
        return isinstance(self.motion, Kinematics)

    @property
    def maneuver(self) -> Optional[Maneuver]:
        """The catalogue entry of a maneuver case (None otherwise)."""
        return MANEUVERS.get(self.case) if isinstance(self.motion, Ramp) else None

    @property
    def kinematics(self) -> Kinematics:
        """The harmonic motion of the case (InvalidValue for another motion)."""
        if not self.harmonic:
            raise InvalidValue('case', f'case = {self.case!r} is invalid: allowed a harmonic '
                                       'motion (use CaseConfig.motion)')
        return self.motion

    @property
    def period(self) -> float:
        """Reference period ``T̂`` of the motion [c/U∞] (a maneuver's: its start setting's)."""
        return float(self.motion.period)

    @property
    def shortest_period(self) -> float:
        """Shortest period the motion goes through [c/U∞] (sets the output sampling)."""
        if isinstance(self.motion, Ramp):
            return 2.0 * math.pi / max(self.motion.start.k, self.motion.end.k)
        return self.period

    @property
    def default_steps_per_period(self) -> int:
        """The level's steps per period, scaled so Δt is the level's at any k.

        A level's Δt is set for the thesis's period 2π/1.41; an off-grid case
        with another k keeps that Δt (and so its Courant number bound).
        """
        base = self.mesh_level.steps_per_period
        return int(round(base * self.period / (2.0 * math.pi / K_RED)))

    @property
    def n_steps_period(self) -> int:
        """Time steps per (reference) period."""
        return int(self.steps_per_period or self.default_steps_per_period)

    @property
    def dt(self) -> float:
        """Time step ``T̂ / steps_per_period``."""
        return self.period / self.n_steps_period

    def strokes(self, t) -> np.ndarray:
        """Strokes done by time ``t``: ψ/2π of a ramp, ``t / T̂`` otherwise."""
        if isinstance(self.motion, Ramp):
            return self.motion.phase(t) / (2.0 * math.pi)
        return np.asarray(t, dtype=float) / self.period

    @property
    def end_time(self) -> float:
        """End time: ``periods T̂``; a maneuver's first restart write after stroke ``periods``."""
        if not isinstance(self.motion, Ramp):
            return self.periods * self.period
        t_last = float(self.motion.time_at_phase(2.0 * math.pi * self.periods))
        every = checkpoint_interval(self)
        n = int(math.ceil(t_last / self.dt / every - 1e-9)) * every
        return n * self.dt

    @property
    def nu(self) -> float:
        """Kinematic viscosity ``1 / Re`` (c = U∞ = 1)."""
        return 1.0 / self.reynolds

    @property
    def run_name(self) -> str:
        """Directory / output name: the case, suffixed by a non-default pivot, Δt, section, Re."""
        name = self.case
        if abs(self.pivot - 0.25) > 1e-12:
            name += f'_pivot{self.pivot:.4g}'
        if self.steps_per_period and self.steps_per_period != self.default_steps_per_period:
            name += f'_spp{self.steps_per_period}'
        if abs(self.thickness - SECTION_THICKNESS) > 1e-12:
            name += f'_tc{self.thickness:.4g}'
        if abs(self.reynolds - REYNOLDS) > 1e-9:
            name += f'_re{self.reynolds:.6g}'
        return name


def motion_table(motion: Motion, t_end: float,
                 n_per_period: int = 1000) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pivot motion for ``tabulated6DoFMotion`` from t = 0 to at least ``t_end``.

    ``motion`` is any :class:`~npam_ros.core.motion.Motion` (a Kinematics, a
    ramp, a table; rows every ``T̂ / n_per_period`` of its reference period,
    the last at or after ``t_end``, but not past the end of a table).
    Returns ``(t, d, r)``: times (n,), pivot displacement (n, 3) in OpenFOAM
    axes [c], ``(ĥ(t) − ĥ(0)) (sin β, cos β, 0)``, and Euler angles (n, 3)
    in degrees with ``r_z = -(θ(t) - θ(0))``: the mesh is written in the
    initial pose θ(0) (see ``write_case``), and nose-up pitch is a clockwise
    rotation of the OpenFOAM x-y plane.
    """
    period = float(motion.period)
    n = int(math.ceil(t_end / period * n_per_period - 1e-9)) + 1
    t = np.arange(n) * (period / n_per_period)
    t_max = end_of(motion)
    if t[-1] > t_max:
        t = np.append(t[t < t_max], t_max)
    h = motion.plunge(t) - motion.plunge(0.0)
    beta = float(motion.beta)
    d = np.column_stack([h * math.sin(beta), h * math.cos(beta), np.zeros(t.size)])
    dtheta = motion.pitch(t) - motion.pitch(0.0)
    r = np.column_stack([np.zeros(t.size), np.zeros(t.size), -np.degrees(dtheta)])
    return t, d, r


def format_motion_table(t: np.ndarray, d: np.ndarray, r: np.ndarray) -> str:
    """OpenFOAM ``List<Tuple2<scalar, Vector2D<vector>>>`` text of the table."""
    rows = [f'({ti:.15g} (({a:.15g} {b:.15g} {c:.15g}) ({e:.15g} {f:.15g} {g:.15g})))'
            for ti, (a, b, c), (e, f, g) in zip(t, d, r)]
    return f'{len(rows)}\n(\n' + '\n'.join(rows) + '\n)\n'


def parse_motion_table(text: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`format_motion_table`: ``(t, d, r)`` arrays."""
    body = text.split('(', 1)[1]
    nums = np.array(body.replace('(', ' ').replace(')', ' ').split(), dtype=float)
    nums = nums.reshape(-1, 7)
    return nums[:, 0], nums[:, 1:4], nums[:, 4:7]


def transform_points(xy: np.ndarray, pivot: float, d: np.ndarray, r_deg: np.ndarray) -> np.ndarray:
    """Apply the tabulated6DoFMotion map ``x' = R(x - CofG) + CofG + d`` to 2-D points.

    Only the rotation about OpenFOAM z is used (``r_deg[2]``, counter-clockwise
    positive, right-handed).
    """
    a = math.radians(float(r_deg[2]))
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    cg = np.array([pivot, 0.0])
    return (np.asarray(xy) - cg) @ rot.T + cg + np.asarray(d)[:2]


_HDR = """/*--------------------------------*- C++ -*----------------------------------*\\
  Written by npam_ros.cfd.case
\\*---------------------------------------------------------------------------*/
FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    location    "{loc}";
    object      {obj};
}}

"""


def _foam_file(path: str, cls: str, body: str) -> None:
    """Write an OpenFOAM dictionary with a standard header."""
    loc = os.path.basename(os.path.dirname(path))
    with open(path, 'w', encoding='ascii') as fh:
        fh.write(_HDR.format(cls=cls, loc=loc, obj=os.path.basename(path)))
        fh.write(body)


def every_whole(n: int, per: int) -> int:
    """Largest divisor ``s`` of ``n`` steps with ``n / s >= per`` (at least ``per`` per period).

    Used for restart writes and for the output sampling stride, so both fall
    on whole periods.
    """
    for s in range(max(1, n // max(1, per)), 0, -1):
        if n % s == 0:
            return s
    return 1


def checkpoint_interval(cfg: CaseConfig) -> int:
    """Time steps between restart writes: at least ``cfg.checkpoints_per_period`` per period.

    A divisor of the steps per period (:func:`every_whole`), so that every
    period end (and the end time) is a write: with 7050 steps per period
    (k = 0.8 at the level's Δt) a plain ``7050 // 4 = 1762`` would leave the
    last 12 steps of the run unwritten.  A maneuver's periods change, so its
    writes are every ``steps_per_period // checkpoints_per_period`` steps of
    its reference period and its end time is rounded up to one of them.
    """
    if isinstance(cfg.motion, Ramp):
        return max(1, cfg.n_steps_period // max(1, cfg.checkpoints_per_period))
    return every_whole(cfg.n_steps_period, cfg.checkpoints_per_period)


def control_dict(cfg: CaseConfig) -> str:
    """Body of ``system/controlDict``: fixed Δt, restart writes, forces every step."""
    write_every = checkpoint_interval(cfg)
    return f"""application     pimpleFoam;
startFrom       latestTime;
startTime       0;
stopAt          endTime;
endTime         {cfg.end_time:.15g};
deltaT          {cfg.dt:.15g};
writeControl    timeStep;
writeInterval   {write_every};
purgeWrite      2;
writeFormat     binary;
writePrecision  12;
writeCompression off;
timeFormat      general;
timePrecision   12;
runTimeModifiable false;
adjustTimeStep  no;

functions
{{
    forces
    {{
        type            forces;
        libs            ("libforces.so");
        writeControl    timeStep;
        writeInterval   1;
        log             false;
        patches         (airfoil);
        rho             rhoInf;
        rhoInf          1;
        CofR            ({cfg.pivot:.15g} 0 0);
    }}
}}
"""


FV_SCHEMES = """ddtSchemes
{
    default         backward;
}

gradSchemes
{
    default         Gauss linear;
    grad(U)         cellLimited Gauss linear 1;
}

divSchemes
{
    default         none;
    div(phi,U)      Gauss linearUpwind grad(U);
    div((nuEff*dev2(T(grad(U))))) Gauss linear;
}

laplacianSchemes
{
    default         Gauss linear limited corrected 0.5;
}

interpolationSchemes
{
    default         linear;
}

snGradSchemes
{
    default         limited corrected 0.5;
}
"""

FV_SOLUTION = """solvers
{
    p
    {
        solver          GAMG;
        smoother        GaussSeidel;
        tolerance       1e-6;
        relTol          0.05;
    }

    pFinal
    {
        $p;
        relTol          0;
    }

    "(U|UFinal)"
    {
        solver          smoothSolver;
        smoother        symGaussSeidel;
        tolerance       1e-8;
        relTol          0;
    }
}

PIMPLE
{
    momentumPredictor   yes;
    nOuterCorrectors    1;
    nCorrectors         2;
    nNonOrthogonalCorrectors 1;
    correctPhi          no;
    moveMeshOuterCorrectors no;
    checkMeshCourantNo  no;
}
"""


def dynamic_mesh_dict(cfg: CaseConfig) -> str:
    """Body of ``constant/dynamicMeshDict``: rigid motion of the whole mesh."""
    return f"""dynamicFvMesh   dynamicMotionSolverFvMesh;
motionSolverLibs ("libfvMotionSolvers.so");
motionSolver    solidBody;
solidBodyMotionFunction tabulated6DoFMotion;
CofG            ({cfg.pivot:.15g} 0 0);
timeDataFileName "<constant>/6DoF.dat";
"""


def _field(name: str, dim: str, internal: str, far: str, wall: str) -> str:
    """Body of an initial field file."""
    return f"""dimensions      {dim};
internalField   uniform {internal};
boundaryField
{{
    farfield
    {{
{far}
    }}
    airfoil
    {{
{wall}
    }}
    frontAndBack
    {{
        type            empty;
    }}
}}
"""


def write_control(cfg: CaseConfig, case_dir: str) -> None:
    """(Re)write the files that depend on the run length: controlDict and motion table."""
    _foam_file(os.path.join(case_dir, 'system', 'controlDict'), 'dictionary', control_dict(cfg))
    t_table = min(cfg.end_time + cfg.period, end_of(cfg.motion))
    t, d, r = motion_table(cfg.motion, t_table, cfg.table_per_period)
    with open(os.path.join(case_dir, 'constant', '6DoF.dat'), 'w', encoding='ascii') as fh:
        fh.write(format_motion_table(t, d, r))


def write_case(cfg: CaseConfig, case_dir: str, mesh: bool = True) -> str:
    """Write a complete pimpleFoam case into ``case_dir``; returns ``case_dir``.

    With ``mesh=False`` the polyMesh is left untouched (used on resume).
    """
    for sub in ('system', 'constant', '0'):
        os.makedirs(os.path.join(case_dir, sub), exist_ok=True)
    if mesh:
        theta_init = float(cfg.motion.pitch(0.0))
        write_polymesh(build_polymesh(cfg.mesh_level, cfg.span, theta_init, cfg.pivot,
                                      cfg.thickness), case_dir)
    write_control(cfg, case_dir)
    _foam_file(os.path.join(case_dir, 'system', 'fvSchemes'), 'dictionary', FV_SCHEMES)
    _foam_file(os.path.join(case_dir, 'system', 'fvSolution'), 'dictionary', FV_SOLUTION)
    _foam_file(os.path.join(case_dir, 'constant', 'transportProperties'), 'dictionary',
               f'transportModel  Newtonian;\nnu              {cfg.nu:.12g};\n')
    _foam_file(os.path.join(case_dir, 'constant', 'turbulenceProperties'), 'dictionary',
               'simulationType  laminar;\n')
    _foam_file(os.path.join(case_dir, 'constant', 'dynamicMeshDict'), 'dictionary',
               dynamic_mesh_dict(cfg))
    u_far = ('        type            freestreamVelocity;\n'
             '        freestreamValue uniform (1 0 0);')
    u_wall = ('        type            movingWallVelocity;\n'
              '        value           uniform (0 0 0);')
    p_far = ('        type            freestreamPressure;\n'
             '        freestreamValue uniform 0;')
    p_wall = '        type            zeroGradient;'
    _foam_file(os.path.join(case_dir, '0', 'U'), 'volVectorField',
               _field('U', '[0 1 -1 0 0 0 0]', '(1 0 0)', u_far, u_wall))
    _foam_file(os.path.join(case_dir, '0', 'p'), 'volScalarField',
               _field('p', '[0 2 -2 0 0 0 0]', '0', p_far, p_wall))
    return case_dir
