"""Shared vocabulary: validation, kinematics, units, conventions, the section, file locations.

The bottom layer (docs/architecture.md): it imports numpy and nothing else
of the package.
"""
