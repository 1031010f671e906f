"""Own 2-D Navier–Stokes reference data: OpenFOAM case generation, queue, post-processing.

Pure Python (no ROS imports).  ``mesh`` writes the NACA 0012 O-grid,
``case`` the pimpleFoam case, ``queue`` runs cases sequentially and
``postprocess`` turns forces into force-history CSV files.  See docs/cfd.md.
"""
