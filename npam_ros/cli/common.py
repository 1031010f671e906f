"""What every ``npam`` sub-command shares: the one-line error and the text tables."""

from __future__ import annotations

from typing import List, Sequence, Tuple


class CliError(Exception):
    """An error to print as one line before exiting with status 2."""


def table(rows: Sequence[Tuple[str, str]]) -> str:
    """Two aligned columns, one ``(label, value)`` per line."""
    width = max(len(k) for k, _ in rows)
    return '\n'.join(f'{k:<{width}}  {v}' for k, v in rows)


def stats_rows(comp) -> List[Tuple[str, str]]:
    """Rows of ε_avg, ε_max, σ of Ct and Cz of a comparison, and how it was compared."""
    rows = [('', 'eps_avg    eps_max    sigma')]
    for label, st in (('Ct', comp.ct), ('Cz', comp.cz)):
        rows.append((label, f'{st.eps_avg:<10.4f} {st.eps_max:<10.4f} {st.sigma:.4f}'))
    if getattr(comp, 'method', ''):
        rows.append(('compared over', comp.method))
    return rows


def stroke_rows(comp) -> List[Tuple[str, str]]:
    """One row per stroke of a comparison: Ct and Cz ε_avg/ε_max/σ (and the change phase)."""
    rows = []
    for s in comp.strokes:
        phase = f', {s.phase}' if getattr(s, 'phase', '') else ''
        rows.append((f'stroke {s.index} ({s.direction}{phase})',
                     f'Ct {s.ct.eps_avg:.4f}/{s.ct.eps_max:.4f}/{s.ct.sigma:.4f}  '
                     f'Cz {s.cz.eps_avg:.4f}/{s.cz.eps_max:.4f}/{s.cz.sigma:.4f}'))
    return rows
