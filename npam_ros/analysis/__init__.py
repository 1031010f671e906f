"""Off-board analysis: statistics, chapter-3 fits, model fits and studies, plots, reports.

Never imported by the onboard path (a test holds it).  Imports
:mod:`npam_ros.core`, :mod:`npam_ros.models`, :mod:`npam_ros.io` and the
ROS-free :mod:`npam_ros.estimator` (docs/architecture.md).
"""
