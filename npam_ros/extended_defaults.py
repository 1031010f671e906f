"""The extended model shipped with the package: terms, global constants, provenance.

``npam_ros/data/extended_constants.json`` holds the recommended extended
model (:func:`npam_ros.extended_fit.recommended_spec`) with its constants
fitted on every reference case in ``npam_ros/data/reference`` (our OpenFOAM
runs, docs/cfd.md), written by ``python -m npam_ros.extended_fit
--write-constants``.  The estimator's ``model = extended`` loads it
(:func:`load_extended`).  File layout (JSON object)::

    {"label": str, "terms": {Terms fields}, "constants": {ExtendedConstants fields},
     "pivot": x_p/c, "fitted_on": [case names], "provenance": {...}}

All constants are nondimensional (docs/conventions.md); the file is
validated on load and every error names the field and what is allowed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
import json
import os
from typing import Any, Dict, Optional, Tuple

from .unsteady import ExtendedConstants, ExtendedModel, Terms

DEFAULT_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'data',
                            'extended_constants.json')
"""The shipped extended-model file."""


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


__all__ = ['DEFAULT_PATH', 'ExtendedDefaults', 'load_extended', 'save_extended',
           'model_from_dict', 'model_to_dict']
