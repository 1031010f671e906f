"""npam_ros: NPAM aerodynamic force estimation for plunging and pitching airfoils.

The top-level package is the ROS-free model library (it imports numpy and
scipy only).  ROS 2 adapters live in :mod:`npam_ros.nodes` and are imported
only by the node entry points.

Conventions (frames, signs, units) are written down once, in
``docs/conventions.md``; every function cites the thesis equation it
implements (E. Morales Tirado, *Aerodynamic models for high-amplitude, low
Reynolds flapping airfoils*, BSc thesis, UC3M).
"""

__version__ = '0.1.0'
