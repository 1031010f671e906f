"""The models' shipped constants: loaders and writers of the extended and vortex files.

``npam_ros/data/extended_constants.json`` holds the extended model that
``npam study extended`` selects (:func:`npam_ros.analysis.extended_fit.select`,
by leave-one-case-out score among its candidates) with its constants fitted
on every reference case in ``npam_ros/data/reference`` (our
OpenFOAM runs, docs/cfd.md), written by ``npam study extended``.  The
estimator's ``model = extended`` loads it (:func:`load_extended`).  File
layout (JSON object)::

    {"label": str, "terms": {Terms fields}, "constants": {ExtendedConstants fields},
     "pivot": x_p/c, "fitted_on": [case names], "provenance": {...}}

``npam_ros/data/vortex_constants.json`` holds the vortex model's parameters
(:class:`~npam_ros.models.vortex.VortexParams`) as chosen by ``npam study
vortex`` (:mod:`npam_ros.analysis.vortex_fit`)::

    {"model": "vortex (LDVM)", "params": {VortexParams fields}, "provenance": {...},
     "moment": {MomentLaw fields, "provenance": {...}}}

The optional ``moment`` object is the moment law on the vortex model's
force chosen by ``npam study moment --write-vortex-moment``
(:func:`load_vortex_moment`; absent: the angular-impulse moment).  The
extended file's moment constants (``g_am_moment``, ``xcp0``, ``xcp_sep``,
``terms.cop_law``) are written by ``npam study moment --write-constants``;
files without them load with the theory values (``g_am_moment`` 1,
``xcp0`` ¼, ``xcp_sep`` 0, ``sin2``).

All constants are nondimensional (docs/conventions.md); the files are
validated on load and every error names the field and what is allowed.
:func:`load_extended_fresh` and :func:`load_vortex_fresh` re-read a file only
when it changed on disk (the estimator calls them per update).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from functools import lru_cache
import json
import math
import os
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple, Union

from npam_ros.core.resources import data_file
from npam_ros.core.validation import check_range
from npam_ros.models.moment import MomentLaw
from npam_ros.models.unsteady import ExtendedConstants, ExtendedModel, Terms
from npam_ros.models.vortex import VortexParams

DEFAULT_PATH = str(data_file('extended_constants.json'))
"""The shipped extended-model file."""
DEFAULT_VORTEX = data_file('vortex_constants.json')
"""The shipped vortex-model file."""


@dataclass(frozen=True)
class ExtendedDefaults:
    """A loaded extended-model file."""

    label: str
    model: ExtendedModel
    fitted_on: Tuple[str, ...]
    provenance: Dict[str, Any]
    path: str = ''


def _fields(cls, raw: Any, where: str) -> Dict[str, Any]:
    if not isinstance(raw, dict):
        raise ValueError(f'{where} = {raw!r} is invalid: allowed a JSON object')
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(raw) - names)
    if unknown:
        raise ValueError(f'{where}.{unknown[0]} is invalid: allowed keys '
                         f'{", ".join(sorted(names))}')
    return raw


def model_from_dict(d: Dict[str, Any], where: str = 'extended model') -> ExtendedDefaults:
    """Build :class:`ExtendedDefaults` from the file's JSON object (ValueError naming the key)."""
    if not isinstance(d, dict):
        raise ValueError(f'{where} = {type(d).__name__} is invalid: allowed a JSON object')
    for key in ('terms', 'constants'):
        if key not in d:
            raise ValueError(f'{where}.{key} is missing: allowed an object of '
                             f'{"Terms" if key == "terms" else "ExtendedConstants"} fields')
    try:
        terms = Terms(**_fields(Terms, d['terms'], f'{where}.terms'))
        consts = {k: float(v) for k, v in _fields(ExtendedConstants, d['constants'],
                                                  f'{where}.constants').items()}
        model = ExtendedModel(ExtendedConstants(**consts), terms, float(d.get('pivot', 0.25)))
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{where}: {exc}') from None
    return ExtendedDefaults(str(d.get('label', 'extended')), model,
                            tuple(str(c) for c in d.get('fitted_on', ())),
                            dict(d.get('provenance', {})))


def model_to_dict(label: str, model: ExtendedModel, fitted_on, provenance) -> Dict[str, Any]:
    """The JSON object of an extended-model file (inverse of :func:`model_from_dict`)."""
    return {'label': label, 'terms': asdict(model.terms), 'constants': asdict(model.constants),
            'pivot': model.pivot, 'fitted_on': list(fitted_on), 'provenance': dict(provenance)}


def load_extended(path: Optional[str] = None) -> ExtendedDefaults:
    """Load an extended-model file (default: the shipped one)."""
    path = path or DEFAULT_PATH
    try:
        with open(path, encoding='utf-8') as fh:
            raw = json.load(fh)
    except OSError as exc:
        raise ValueError(f'extended model file = {path!r} is invalid: {exc.strerror}') from None
    except json.JSONDecodeError as exc:
        raise ValueError(f'extended model file = {path!r} is invalid: not JSON ({exc})') from None
    out = model_from_dict(raw, f'extended model file {os.path.basename(path)}')
    return ExtendedDefaults(out.label, out.model, out.fitted_on, out.provenance, path)


def save_extended(path: str, label: str, model: ExtendedModel, fitted_on,
                  provenance) -> str:
    """Write an extended-model file; returns its path."""
    with open(path, 'w', encoding='utf-8') as fh:
        json.dump(model_to_dict(label, model, fitted_on, provenance), fh, indent=1)
        fh.write('\n')
    return path


FITTED_ON_FORCE = ('moment', 'force')
"""Objects of a vortex file fitted on the model's force (:func:`save_vortex_moment`,
:func:`save_vortex_force`): valid only with the parameters they were fitted with."""


def save_vortex(path: Union[str, Path], params: VortexParams, provenance: dict) -> List[str]:
    """Store vortex-model parameters with how they were chosen (JSON); returns what it dropped.

    A file already at ``path`` keeps its objects of :data:`FITTED_ON_FORCE`
    if its parameters are ``params`` (to 1e-9 relative): they were fitted on
    this very force.  If the parameters change they are dropped, and their
    names returned, so that a moment law is never served with a force it
    was not fitted on.
    """
    kept, dropped = {}, []
    try:
        with open(path, encoding='utf-8') as f:
            old = json.load(f)
    except (OSError, ValueError):
        old = None
    if isinstance(old, dict):
        present = [k for k in FITTED_ON_FORCE if k in old]
        if _same_params(old.get('params'), asdict(params)):
            kept = {k: old[k] for k in present}
        else:
            dropped = present
    with open(path, 'w', encoding='utf-8') as f:
        json.dump({'model': 'vortex (LDVM)', 'params': asdict(params),
                   'provenance': provenance, **kept}, f, indent=1, ensure_ascii=False)
        f.write('\n')
    return dropped


def _same_params(old, new: Dict[str, Any]) -> bool:
    """Whether a file's ``params`` object holds ``new`` (numbers to 1e-9 relative)."""
    if not isinstance(old, dict) or set(old) != set(new):
        return False
    return all(old[k] == v or (isinstance(v, float) and isinstance(old[k], (int, float))
                               and math.isclose(old[k], v, rel_tol=1e-9))
               for k, v in new.items())


def _read_vortex_file(path) -> Any:
    """The parsed JSON of a vortex constants file; ValueError naming the file."""
    try:
        with open(path, encoding='utf-8') as f:
            return json.load(f)
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f'vortex constants file {str(path)!r} is invalid: {exc}') from None


def load_vortex(path: Optional[Union[str, Path]] = None) -> VortexParams:
    """The vortex parameters of ``path`` (default: the shipped file); ValueError naming a field."""
    path = path or DEFAULT_VORTEX
    doc = _read_vortex_file(path)
    raw = doc.get('params') if isinstance(doc, dict) else None
    if not isinstance(raw, dict):
        raise ValueError(f"vortex constants file {str(path)!r} is invalid: allowed a JSON "
                         "object with a 'params' object")
    known = set(VortexParams.__dataclass_fields__)
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ValueError(f'vortex constants file {str(path)!r}: params {unknown} are invalid: '
                         f'allowed {sorted(known)}')
    return VortexParams(**raw)


def load_vortex_moment(path: Optional[Union[str, Path]] = None) -> Optional[MomentLaw]:
    """The moment law of a vortex file (default: the shipped one), or None if it has none.

    None means the vortex model's own angular-impulse moment; ValueError
    naming the field on a bad ``moment`` object.
    """
    path = path or DEFAULT_VORTEX
    doc = _read_vortex_file(path)
    raw = doc.get('moment') if isinstance(doc, dict) else None
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise ValueError(f"vortex constants file {str(path)!r}: moment = {raw!r} is invalid: "
                         'allowed a JSON object of MomentLaw fields')
    law = {k: v for k, v in raw.items() if k != 'provenance'}
    try:
        return MomentLaw(**_fields(MomentLaw, law, 'moment'))
    except (TypeError, ValueError) as exc:
        raise ValueError(f'vortex constants file {str(path)!r}: {exc}') from None


def load_vortex_pitch_gain(path: Optional[Union[str, Path]] = None) -> float:
    """The gain γ of the vortex force's pitch-coupled added mass in a vortex file (1: theory).

    The ``force`` object's ``pitch_added_mass_gain``
    (:func:`npam_ros.models.unsteady.pitch_added_mass_force`; the force is
    ``F̂_vortex + (γ − 1) F̂_p``), 1 when the file has none; ValueError
    naming the field outside [0, 2].
    """
    path = path or DEFAULT_VORTEX
    doc = _read_vortex_file(path)
    raw = doc.get('force') if isinstance(doc, dict) else None
    if raw is None:
        return 1.0
    value = raw.get('pitch_added_mass_gain', 1.0) if isinstance(raw, dict) else raw
    try:
        return check_range('force.pitch_added_mass_gain', value, 0.0, 2.0)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'vortex constants file {str(path)!r}: {exc}') from None


def save_vortex_force(path: Union[str, Path], pitch_gain: float, provenance: dict) -> None:
    """Add (or replace) the ``force`` object of the vortex file at ``path``; the rest is kept."""
    with open(path, encoding='utf-8') as f:
        doc = json.load(f)
    doc['force'] = {'pitch_added_mass_gain': float(pitch_gain), 'provenance': dict(provenance)}
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(doc, f, indent=1, ensure_ascii=False)
        f.write('\n')


def save_vortex_moment(path: Union[str, Path], law: MomentLaw, provenance: dict) -> None:
    """Add (or replace) the ``moment`` object of the vortex file at ``path``; the rest is kept."""
    with open(path, encoding='utf-8') as f:
        doc = json.load(f)
    doc['moment'] = {**asdict(law), 'provenance': dict(provenance)}
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(doc, f, indent=1, ensure_ascii=False)
        f.write('\n')


def _load_fresh(load: Callable[[Optional[str]], Any], path: str, default) -> Any:
    """``load(path or None)`` ('' = the shipped ``default``), re-read when the file changes."""
    try:
        stamp = os.stat(path or default).st_mtime_ns
    except OSError:
        stamp = -1                  # load raises the error naming the file
    return _load_cached(load, path, stamp)


@lru_cache(maxsize=16)
def _load_cached(load, path: str, mtime_ns: int):
    return load(path or None)


def load_vortex_fresh(path: str) -> VortexParams:
    """The vortex parameters at ``path`` ('' = shipped), re-read when the file changes."""
    return _load_fresh(load_vortex, path, DEFAULT_VORTEX)


def load_vortex_moment_fresh(path: str) -> Optional[MomentLaw]:
    """The moment law of the vortex file at ``path`` ('' = shipped), re-read when it changes."""
    return _load_fresh(load_vortex_moment, path, DEFAULT_VORTEX)


def load_vortex_pitch_gain_fresh(path: str) -> float:
    """The pitch added-mass gain of the vortex file at ``path`` ('' = shipped), re-read."""
    return _load_fresh(load_vortex_pitch_gain, path, DEFAULT_VORTEX)


def load_extended_fresh(path: str) -> ExtendedDefaults:
    """The extended-model file at ``path`` ('' = shipped), re-read when it changes on disk."""
    return _load_fresh(load_extended, path, DEFAULT_PATH)


__all__ = ['DEFAULT_PATH', 'DEFAULT_VORTEX', 'ExtendedDefaults', 'FITTED_ON_FORCE',
           'load_extended',
           'load_extended_fresh', 'load_vortex', 'load_vortex_fresh', 'load_vortex_moment',
           'load_vortex_moment_fresh', 'load_vortex_pitch_gain', 'load_vortex_pitch_gain_fresh',
           'model_from_dict', 'model_to_dict', 'save_extended', 'save_vortex',
           'save_vortex_force', 'save_vortex_moment']
