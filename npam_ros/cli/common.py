"""What every ``npam`` sub-command shares: the one-line error and the text tables."""

from __future__ import annotations

import argparse
import math
from typing import List, Sequence, Tuple


class CliError(Exception):
    """An error to print as one line before exiting with status 2."""


def threshold(text: str) -> float:
    """An ε_avg threshold flag: a finite number ≥ 0, else argparse's one-line error."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f'{text!r} is invalid: allowed a finite eps_avg >= 0')
    return value


def table(rows: Sequence[Tuple[str, str]]) -> str:
    """Two aligned columns, one ``(label, value)`` per line."""
    width = max(len(k) for k, _ in rows)
    return '\n'.join(f'{k:<{width}}  {v}' for k, v in rows)


def _eta(x: float) -> str:
    return f'{x:.4f}' if math.isfinite(x) else 'n/a (needs mean Ct > 0 and C_P > 0)'


def stats_rows(comp) -> List[Tuple[str, str]]:
    """Rows of ε_avg, ε_max, σ of Ct, Cz, C_m and C_P of a comparison, and how it was compared.

    A missing C_m or C_P (a side without a moment, or unknown rates) is a
    row saying why (``n/a (no moment in the model)``), never a zero; with
    C_P come the mean power ``C̄_P = P̄ / (½ ρ U∞³ c b)`` and the efficiency
    ``η = C̄t / C̄_P`` of model and reference side by side.
    """
    rows = [('', 'eps_avg    eps_max    sigma')]
    for label, st, note in (('Ct', comp.ct, ''), ('Cz', comp.cz, ''),
                            ('Cm', getattr(comp, 'cm', None), getattr(comp, 'cm_note', '')),
                            ('C_P', getattr(comp, 'cp', None), getattr(comp, 'cp_note', ''))):
        rows.append((label, note if st is None else
                     f'{st.eps_avg:<10.4f} {st.eps_max:<10.4f} {st.sigma:.4f}'))
    pw = getattr(comp, 'power', None)
    if pw is not None:
        rows += [('mean C_P', f'model {pw.cp_model:+.4f}, reference {pw.cp_ref:+.4f}  '
                              '(P_bar / (0.5 rho U^3 c b), the power the wing supplies)'),
                 ('eta', f'model {_eta(pw.eta_model)}, reference {_eta(pw.eta_ref)}  '
                         '(mean Ct / mean C_P)')]
    if getattr(comp, 'method', ''):
        rows.append(('compared over', comp.method))
    return rows


def stroke_rows(comp) -> List[Tuple[str, str]]:
    """One row per stroke: Ct, Cz (and C_m) ε_avg/ε_max/σ, and the change phase."""
    rows = []
    for s in comp.strokes:
        phase = f', {s.phase}' if getattr(s, 'phase', '') else ''
        cm = getattr(s, 'cm', None)
        rows.append((f'stroke {s.index} ({s.direction}{phase})',
                     f'Ct {s.ct.eps_avg:.4f}/{s.ct.eps_max:.4f}/{s.ct.sigma:.4f}  '
                     f'Cz {s.cz.eps_avg:.4f}/{s.cz.eps_max:.4f}/{s.cz.sigma:.4f}'
                     + ('' if cm is None else
                        f'  Cm {cm.eps_avg:.4f}/{cm.eps_max:.4f}/{cm.sigma:.4f}')))
    return rows


def threshold_failures(args, comp) -> List[str]:
    """What exceeds ``--max-eps-ct``, ``--max-eps-cz`` and ``--max-eps-cm`` (ε_avg), one each.

    A C_m threshold with no C_m to check (a side without a moment) fails too.
    """
    failed = []
    for flag, label, st, note in (
            ('max_eps_ct', 'Ct', comp.ct, ''), ('max_eps_cz', 'Cz', comp.cz, ''),
            ('max_eps_cm', 'Cm', getattr(comp, 'cm', None), getattr(comp, 'cm_note', ''))):
        limit = getattr(args, flag, None)
        if limit is None:
            continue
        if st is None:
            failed.append(f'{label} eps_avg {note}: --max-eps-cm {limit} cannot be checked')
        elif st.eps_avg > limit:
            failed.append(f'{label} eps_avg {st.eps_avg:.4f} > {limit}')
    return failed
