"""npam_ros: NPAM aerodynamic force estimation for plunging and pitching airfoils.

The package is layered (docs/architecture.md): ``core`` (vocabulary),
``models`` (NPAM, the extended and the vortex model), ``estimator`` (the
ROS-free onboard estimator), ``io`` (files and bags), ``analysis`` and
``cfd`` (off-board), ``ros`` (the nodes; the only code importing rclpy) and
``cli`` (the ``npam`` command).  The names below are the curated entry
points; each is imported on first use, so ``import npam_ros`` loads nothing::

    from npam_ros import Kinematics, predict, thesis_case
    r = predict(thesis_case('1003').kinematics, thesis_case('1003').coefficients)

Conventions (frames, signs, units) are written down once, in
``docs/conventions.md`` and :mod:`npam_ros.core.conventions`; every function
cites the thesis equation it implements (E. Morales Tirado, *Aerodynamic
models for high-amplitude, low Reynolds flapping airfoils*, BSc thesis, UC3M).
"""

__version__ = '0.1.0'

_API = {
    'Kinematics': 'npam_ros.core.kinematics',
    'KinematicsSI': 'npam_ros.core.units',
    'Scale': 'npam_ros.core.units',
    'Coefficients': 'npam_ros.models.coefficients',
    'thesis_case': 'npam_ros.models.cases',
    'predict': 'npam_ros.models.npam',
    'ExtendedModel': 'npam_ros.models.unsteady',
    'load_extended': 'npam_ros.models.constants',
    'load_vortex': 'npam_ros.models.constants',
    'VortexParams': 'npam_ros.models.vortex',
    'periodic_forces': 'npam_ros.models.vortex',
    'EstimatorConfig': 'npam_ros.estimator',
    'EstimatorCore': 'npam_ros.estimator',
    'run_offline': 'npam_ros.estimator',
    'ForceHistory': 'npam_ros.io.force_history',
    'read_force_history': 'npam_ros.io.force_history',
    'write_force_history': 'npam_ros.io.force_history',
    'compare_coefficients': 'npam_ros.analysis.statistics',
}
__all__ = sorted(_API) + ['__version__']


def __getattr__(name):
    """Import a curated name on first use (PEP 562)."""
    if name not in _API:
        raise AttributeError(f'module npam_ros has no attribute {name!r}')
    import importlib
    value = getattr(importlib.import_module(_API[name]), name)
    globals()[name] = value
    return value
