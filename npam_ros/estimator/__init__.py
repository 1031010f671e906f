"""The onboard estimator without ROS: parameters, updates, stream pairing, strokes, events.

:class:`~npam_ros.estimator.core.EstimatorCore` takes stamped plunge and pitch
samples and returns the events the node publishes;
:func:`~npam_ros.estimator.core.run_offline` is its exact offline twin.
Imports :mod:`npam_ros.core` and :mod:`npam_ros.models` only
(docs/architecture.md).
"""

from npam_ros.estimator.core import EstimatorCore, joint_values, OfflineRun, run_offline, \
    stroke_window
from npam_ros.estimator.events import Event, Fault, SampleForce, StrokeMean, UpdateApplied
from npam_ros.estimator.parameters import check_parameter, EstimatorConfig, parameter_table, \
    ParameterError, PARAMETERS, params_yaml, ParamSpec, SPECS
from npam_ros.estimator.updates import compute_update, ExtendedSampler, identify_and_update, \
    ModelUpdate, TableState

__all__ = ['EstimatorConfig', 'EstimatorCore', 'Event', 'ExtendedSampler', 'Fault',
           'ModelUpdate', 'OfflineRun', 'PARAMETERS', 'ParamSpec', 'ParameterError', 'SPECS',
           'SampleForce', 'StrokeMean', 'TableState', 'UpdateApplied', 'check_parameter',
           'compute_update', 'identify_and_update', 'joint_values', 'parameter_table',
           'params_yaml', 'run_offline', 'stroke_window']
