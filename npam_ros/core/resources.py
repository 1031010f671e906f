"""Where the package's files are: bundled data, the default configuration, the bags.

One locator for every file the package ships, whether it runs from the
source tree, from a ``pip install`` (the data files then live under
``sys.prefix/share/npam_ros``) or from a colcon install (the ament index).
"""

from __future__ import annotations

from importlib import metadata
import os
from pathlib import Path
import sys
from typing import List, Optional

PACKAGE = 'npam_ros'
PACKAGE_DIR = Path(__file__).resolve().parent.parent
"""The ``npam_ros`` Python package directory."""
DATA_DIR = PACKAGE_DIR / 'data'
"""Bundled data: the thesis's tables, shipped constants, our reference force histories."""
REFERENCE_DIR = DATA_DIR / 'reference'
"""Our OpenFOAM reference force histories (``<case>.csv`` + provenance ``.json``)."""
OFFGRID_DIR = REFERENCE_DIR / 'offgrid'
"""Validation runs off the thesis's grid."""
SETTINGS_DIR = REFERENCE_DIR / 'settings'
"""Periodic runs at settings a maneuver's change passes through (sweeps/maneuver_settings.yaml)."""
CALIBRATION_DIR = REFERENCE_DIR / 'calibration'
"""Runs of the airfoil at rest that the vortex model's viscous constants come from."""
SOURCE_TREE = PACKAGE_DIR.parent
"""The repository root when running from a source checkout."""


def data_file(name: str) -> Path:
    """A file of :data:`DATA_DIR` (e.g. ``'extended_constants.json'``)."""
    return DATA_DIR / name


def installed_share_dir() -> Optional[Path]:
    """The ``share/npam_ros`` that ``pip install`` wrote beside this very package, or ``None``.

    Read from the installed distribution's file list, so it is found
    wherever pip put it (a virtual environment, ``--prefix``, ``--user``,
    Debian's ``/usr/local``), with nothing to source.
    """
    try:
        dists = list(metadata.distributions(name=PACKAGE))
    except Exception:  # noqa: B902 - broken metadata of some other package: not found
        return None
    for dist in dists:
        try:
            here = Path(dist.locate_file(f'{PACKAGE}/__init__.py')).resolve()
        except (OSError, TypeError):
            continue
        if here != PACKAGE_DIR / '__init__.py':
            continue                       # another copy of the package on sys.path
        for f in dist.files or ():
            parts = Path(str(f)).parts
            if parts[-3:] == ('share', PACKAGE, 'package.xml'):
                return Path(dist.locate_file(f)).resolve().parent
    return None


def share_dirs() -> List[Path]:
    """Candidate ``share/npam_ros`` directories, most specific first.

    The ament index (a colcon install; ``AMENT_PREFIX_PATH``), then the one
    ``pip install`` wrote for this package (:func:`installed_share_dir`), then
    the interpreter's prefix.
    """
    out: List[Path] = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            out.append(Path(prefix) / 'share' / PACKAGE)
    installed = installed_share_dir()
    if installed is not None:
        out.append(installed)
    out.append(Path(sys.prefix) / 'share' / PACKAGE)
    return out


def _find(relative: str) -> Optional[Path]:
    here = SOURCE_TREE / relative
    if here.is_file():
        return here
    for share in share_dirs():
        path = share / relative
        if path.is_file():
            return path
    return None


def config_file(name: str = 'estimator.yaml') -> Optional[Path]:
    """The estimator's default parameters file: the source tree's, else the installed one."""
    return _find(f'config/{name}')


def bundled_bag(name: str = 'case_1003.mcap') -> Path:
    """A bag of ``bags/``: from the source tree, else the installed share directory.

    Raises FileNotFoundError naming the places looked in.
    """
    path = _find(f'bags/{name}')
    if path is None:
        places = [str(SOURCE_TREE / 'bags')] + [str(s / 'bags') for s in share_dirs()]
        raise FileNotFoundError(f'bundled bag {name} not found in {", ".join(places)}')
    return path


def interface_share_dirs() -> List[Path]:
    """``share`` directories that may hold ROS interface files (``pkg/msg/Type.msg``)."""
    dirs = [Path(p) / 'share' for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
            if p]
    dirs.append(Path(sys.prefix) / 'share')
    return dirs
