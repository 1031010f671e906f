"""Own 2-D Navier–Stokes reference data: OpenFOAM case generation, queue, post-processing.

Pure Python (no ROS imports).  ``mesh`` writes the NACA 0012 O-grid,
``case`` the pimpleFoam case, ``queue`` runs cases and ``postprocess`` turns
forces into force-history CSV files; ``report`` summarises the runs.  See
docs/cfd.md.  Off-board: imports :mod:`npam_ros.core`, :mod:`npam_ros.models`,
:mod:`npam_ros.io` and :mod:`npam_ros.analysis` (docs/architecture.md).
"""
