"""Own 2-D Navier–Stokes reference data: OpenFOAM case generation, sweeps on Dask, post-processing.

Pure Python (no ROS).  ``mesh`` writes the O-grid of any symmetric NACA
4-digit section, ``case`` the pimpleFoam case, ``queue`` runs one case
(resume, lock, post-process), ``sweep`` reads sweep files, ``engine`` runs
their cases as Dask tasks and ``postprocess`` turns forces into
force-history CSV files; ``report`` summarises the runs.  See docs/cfd.md.
Off-board: imports :mod:`npam_ros.core`, :mod:`npam_ros.models`,
:mod:`npam_ros.io` and :mod:`npam_ros.analysis` (docs/architecture.md);
Dask only inside the engine's functions.
"""
