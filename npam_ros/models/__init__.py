"""The aerodynamic models: NPAM (the thesis), the extended unsteady model, the vortex model.

Momentum theory, the lift/drag/efficiency laws, the thesis's 18 cases,
:mod:`~npam_ros.models.npam` (Option 1 and 2), :mod:`~npam_ros.models.unsteady`
(added mass, rotational circulation, Wagner lag, Theodorsen–Garrick),
:mod:`~npam_ros.models.vortex` (LDVM) and its onboard correction table, the
shipped constants' loaders.  Imports :mod:`npam_ros.core` only
(docs/architecture.md).
"""
