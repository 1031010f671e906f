#!/usr/bin/env python3
"""Regenerate the figures the README (and the docs it points to) quote.

Every quoted figure sits between markers ``<!-- fig:NAME -->…<!-- /fig -->``
in the files of :data:`FILES`; this script computes each figure and rewrites
the text between its markers.  ``--check`` rewrites nothing and exits 1 when
a marker differs from the figure.

* Study figures are read from what ``npam report`` and ``npam study``
  generate (``docs/dns_report.md`` and the ``docs/*_results.md`` reports), from
  the shipped vortex constants and from ``npam predict``, so
  ``scripts/refresh_reports.sh`` runs this after them.
* Replay figures come from ``npam demo`` and ``npam replay-test`` runs of the
  bundled bags over loopback DDS (:data:`REPLAYS`); with
  ``--replays`` they are run again, otherwise taken from
  ``docs/readme_figures.json``.  They do not depend on timing: the replay
  publishes reliably and waits for its subscribers, the estimator's output is
  a function of the samples alone as long as each update is computed in the
  stroke it has (a run with a late one is refused), the marched vortex model
  steps inline on the samples, and the vortex table run is given the bag's
  kinematics as nominal, so its table is ready before the first sample (the
  demo's ``models.png`` becomes ``docs/img/demo_1003.png``).  The
  one figure that does depend on timing (the vortex table on a bag of other
  kinematics without them) is not quoted as a number.

Every figure is kept in ``docs/readme_figures.json``; ``test/test_readme.py``
holds the markers equal to it and the study figures equal to their sources,
and (slow, DDS) runs the replays again.

Usage: ``python scripts/readme_figures.py [--replays] [--check] [--domain-id N]``
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
import tempfile
from typing import Dict, List, Optional, Tuple

REPO = Path(__file__).resolve().parent.parent
FIGURES = REPO / 'docs' / 'readme_figures.json'
FILES = ('README.md', 'bags/README.md', 'docs/extended_model.md', 'docs/vortex_model.md',
         'docs/ros_interface.md')
"""Files whose markers this script rewrites (paths from the repository root)."""
MARKER = re.compile(r'<!-- fig:([a-z0-9_]+) -->(.*?)<!-- /fig -->', re.S)

STUDY_ROWS = {
    # name: (document, heading the table follows, first cell of the row, cells)
    'npam_dns': ('docs/dns_report.md', '| model | cases | mean Ct', 'Opt 2, E constant', (2, 4)),
    'npam_thesis': ('docs/dns_report.md', '| model | cases | mean Ct', 'Opt 2, E constant',
                    (3, 5)),
    'extended_loco': ('docs/extended_results.md', '## Selection',
                      'E*, theory lift (cl_sin = π, cl_0 = 0)', (2, 3)),
    'extended_offgrid': ('docs/extended_results.md', '## Off-grid validation',
                         'E*, theory lift (cl_sin = π, cl_0 = 0) [fitted on the grid]', (7, 8)),
    'npam_table_offgrid': ('docs/extended_results.md', '## Off-grid validation',
                           'NPAM Opt 2, E constant, thesis table (1003)', (7, 8)),
    'vortex_flat_ct': ('docs/vortex_results.md', '## 18-case means',
                       'vortex, flat plate (no pressure force on the thickness)', (1,)),
}
"""Study figures read from a table row of a generated report, cells joined by `` / ``."""
_CM_MEANS = ('docs/moment_results.md', '## 18-case means (LOCO unless marked)')
for _name, _label in (('cm_zero', 'zero moment (the thesis: NPAM has none)'),
                      ('cm_theodorsen', 'Theodorsen (1935)'),
                      ('cm_vortex_own', 'vortex model, its angular-impulse moment '
                                        '(no moment constant)'),
                      ('cm_best', 'vortex force + moment law: centre of pressure fitted, '
                                  'no non-circulatory moment'),
                      ('cm_law_gain', 'vortex force + moment law: all three fitted')):
    STUDY_ROWS[f'{_name}_loco'] = (*_CM_MEANS, _label, (2,))
    STUDY_ROWS[f'{_name}_offgrid'] = (*_CM_MEANS, _label, (5,))
for _name, _h in (('cm_ceiling_fixed', '0'), ('cm_ceiling_h2', '2')):
    STUDY_ROWS[_name] = ('docs/moment_results.md', 'How far a centre of pressure can go',
                         _h, (1,))

_HELD = ('docs/maneuver_results.md', '## The settings the change passes through')
_POWER = ('docs/moment_results.md', '## Power and efficiency')
_BEST_CM = 'vortex force + moment law: centre of pressure fitted, no non-circulatory moment'
STUDY_CELLS = {
    # name: (document, heading the table follows, first cell of the row, cell) as written
    'held_kthm_during': (*_HELD, 'k-thm-down', 2),
    'held_kthm_held': (*_HELD, 'k-thm-down', 3),
    'held_kthm_ratio': (*_HELD, 'k-thm-down', 4),
    'held_kthm_after': (*_HELD, 'k-thm-down', 5),
    'held_kthm_end': (*_HELD, 'k-thm-down', 6),
    'held_kthm_after_ratio': (*_HELD, 'k-thm-down', 7),
    'held_fast_ratio': (*_HELD, 'k-thm-fast', 4),
    'power_best_cp': (*_POWER, _BEST_CM, 1),
    'power_best_eta': (*_POWER, _BEST_CM, 2),
}
"""Study figures that are one table cell of a generated report, as it writes it."""
for _run in ('1003', 'kthm-25', 'kthm-50', 'kthm-75', 'kthm-100'):
    STUDY_ROWS[f'held_{_run.replace("-", "")}_cz'] = (*_HELD, _run, (8,))
_VORTEX = 'docs/vortex_results.md'
for _name, _after, _label, _cols in (
        ('vortex_flat_loco', '## 18-case means',
         'vortex, flat plate (no pressure force on the thickness)', (1, 4)),
        ('vortex_steps250_ct', '## Numerical sensitivity', '250 steps per period', (1,)),
        ('vortex_steps250', '## Numerical sensitivity', '250 steps per period', (1, 2)),
        ('vortex_periods6_ct', '## Numerical sensitivity', '6 periods, average of periods 2–6',
         (1,)),
        ('vortex_wake12_ct', '## Numerical sensitivity', 'far wake cut at 12 c', (1,)),
        ('vortex_lesp0175', '## Every LESP_c of the grid', '0.175', (1, 2)),
        ('vortex_lesp0225', '## Every LESP_c of the grid', '0.225', (1, 2)),
        ('vortex_2002', '## Per case, leave one case out', '2002', (1, 4)),
        ('vortex_2000', '## Per case, leave one case out', '2000', (1, 4)),
        ('vortex_0000', '## Per case, leave one case out', '0000', (1, 4)),
        ('vortex_0005_cz', '## Per case, leave one case out', '0005', (4,)),
        ('vortex_0004_cz', '## Per case, leave one case out', '0004', (4,)),
        ('disc_0005', "## NPAM's momentum core", '0005', (3, 4))):
    STUDY_ROWS[_name] = (_VORTEX, _after, _label, _cols)
_MANEUVERS = 'docs/maneuver_results.md'
for _name, _after, _label in (
        ('npam', '## Mean over the maneuvers', 'NPAM (table)'),
        ('extended', '## Mean over the maneuvers', 'extended, harmonic accelerations'),
        ('vortex', '## Mean over the maneuvers', 'vortex, time-marched')):
    STUDY_ROWS[f'choose_{_name}_maneuvers'] = (_MANEUVERS, _after, _label, (1, 2))
    STUDY_ROWS[f'choose_{_name}_maneuvers_cm'] = (_MANEUVERS, _after, _label, (3,))
STUDY_ROWS['choose_npam_grid_cm'] = (
    *_CM_MEANS, "NPAM Opt 2 + x_cp± per case (ours, not the thesis's)", (2,))
STUDY_ROWS['choose_extended_grid_cm'] = (
    *_CM_MEANS, 'E: centre of pressure fitted, no non-circulatory moment', (2,))
_PATHS = ('## Periodic motion: which vortex path is the default', 'march (default)')
STUDY_ROWS['choose_vortex_grid'] = (_MANEUVERS, *_PATHS, (1, 2))
STUDY_ROWS['choose_vortex_grid_cm'] = (_MANEUVERS, *_PATHS, (3,))
STUDY_ROWS['choose_vortex_offgrid'] = (_MANEUVERS, *_PATHS, (4, 5))
STUDY_ROWS['sparse_33'] = (_MANEUVERS, '## Samples sparser than the steps', '33', (2, 3))
STUDY_ROWS['sparse_1khz'] = (_MANEUVERS, '## Samples sparser than the steps',
                             '1 kHz (≈ 267 on the grid)', (2, 3))
_MESH = (_MANEUVERS, "## The reference's own spread")
STUDY_ROWS['mesh_kthm'] = (*_MESH, ('k-thm-down', 'finer mesh against the reference'), (2, 3))
_ON_FINE = ('k-thm-down', 'vortex, time-marched against the finer mesh')
STUDY_CELLS.update({
    'mesh_kthm_phases': (*_MESH, ('k-thm-down', 'finer mesh against the reference'), 4),
    'mesh_kthm_model_phases': (*_MESH, _ON_FINE, 4),
    'mesh_kthm_model_ratio': (*_MESH, _ON_FINE, 5)})
STUDY_PROSE = {'vortex_numerics_spread': (_VORTEX, r'selection score by up to ([0-9.]+)')}
"""Study figures that are a number in a generated report's text: (document, regex, group 1)."""
STUDY_RATIOS = {'held_kthm_settings_ratio': ('held_kthm_held', 'held_kthm_end')}
"""Figures that are the ratio of two others (two decimals)."""

REPLAYS = {
    'demo': ['demo'],
    'k08_extended': ['replay-test', 'bags/case_1003-k0.8.mcap', '--param', 'model:=extended',
                     '--settle-periods', '2'],
    'k08_vortex': ['replay-test', 'bags/case_1003-k0.8.mcap', '--param', 'model:=vortex',
                   '--settle-periods', '2'],
    'k08_table': ['replay-test', 'bags/case_1003-k0.8.mcap', '--param', 'model:=vortex',
                  '--param', 'vortex_path:=table', '--param', 'nominal_frequency:=2.122',
                  '--settle-periods', '2'],
}
"""The ``npam`` runs of the replay figures (as the README quotes them)."""

REALISATIONS = frozenset({'demo_vortex', 'k08_vortex', 'k08_table'})
"""Figures of the vortex model.  Its point-vortex wake amplifies round-off, and
its compiled loops use the host CPU's vector instructions, so another CPU
computes another realisation of them (docs/vortex_model.md, "One realisation
of a chaotic wake"); the same machine computes the same figure to the digit."""

REALISATION_TOLERANCE = 0.02
"""Largest difference in each ε_avg of a :data:`REALISATIONS` figure that is
still the same figure (three CPUs' code gave figures within 0.007)."""


def _cells(line: str) -> List[str]:
    return [c.strip().strip('*').strip() for c in line.strip().strip('|').split('|')]


def table_row(doc: str, after: str, label) -> List[str]:
    """The cells of the first table row of ``doc`` after the line holding ``after``.

    ``label`` is the row's first cell, or a tuple of its first cells.
    """
    want = list(label) if isinstance(label, tuple) else [label]
    lines = (REPO / doc).read_text(encoding='utf-8').splitlines()
    start = next((i for i, ln in enumerate(lines) if after in ln), None)
    if start is None:
        raise ValueError(f'{doc}: no line with {after!r}: the report changed its layout')
    for ln in lines[start:]:
        if ln.startswith('|') and _cells(ln)[:len(want)] == want:
            return _cells(ln)
    raise ValueError(f'{doc}: no row {label!r} after {after!r}')


def _pair(a: float, b: float) -> str:
    return f'{a:.3f} / {b:.3f}'


def study_figures() -> Dict[str, str]:
    """The figures the reports and the shipped constants give."""
    out = {}
    for name, (doc, after, label, cols) in STUDY_ROWS.items():
        row = table_row(doc, after, label)
        out[name] = ' / '.join(f'{float(row[c]):.3f}' for c in cols)
    for name, (doc, after, label, col) in STUDY_CELLS.items():
        out[name] = table_row(doc, after, label)[col].split(' (')[0]
    for name, (doc, pattern) in STUDY_PROSE.items():
        found = re.search(pattern, (REPO / doc).read_text(encoding='utf-8'))
        if found is None:
            raise ValueError(f'{doc}: no text {pattern!r}: the report changed its wording')
        out[name] = found.group(1).rstrip('.')
    for name, (num, den) in STUDY_RATIOS.items():
        out[name] = f'{float(out[num]) / float(out[den]):.2f}'
    vortex = json.loads((REPO / 'npam_ros' / 'data' / 'vortex_constants.json').read_text())
    params, scores = vortex['params'], vortex['provenance']['scores']
    out['vortex_loco'] = _pair(scores['loco_ct'], scores['loco_cz'])
    out['vortex_offgrid'] = _pair(scores['offgrid_ct'], scores['offgrid_cz'])
    out['vortex_lesp'] = f'{params["lesp_crit"]:g}'
    out['vortex_friction'] = f'{params["friction"]:.3f}'
    out['vortex_suction'] = f'{params["suction"]:.3f}'
    out['compare_1003'] = compare_figure()
    return out


def compare_figure() -> str:
    """ε_avg Ct / Cz (4 digits) of the README's ``npam compare`` example.

    NPAM Option 2 on case 1003 against our OpenFOAM run, by ``npam predict
    --reference`` (the same comparison).
    """
    p = subprocess.run([sys.executable, '-m', 'npam_ros.cli', 'predict', '--case', '1003',
                        '--reference', 'npam_ros/data/reference/1003.csv', '--json'],
                       cwd=REPO, capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, MPLBACKEND='Agg'))
    if p.returncode != 0:
        raise RuntimeError(f'npam predict exited {p.returncode}: {p.stderr.strip()}')
    c = json.loads(p.stdout)['comparison']
    return f'{c["ct"]["eps_avg"]:.4f} / {c["cz"]["eps_avg"]:.4f}'


def _npam(args: List[str], out: Path, domain: int) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(domain), MPLBACKEND='Agg')
    p = subprocess.run([sys.executable, '-m', 'npam_ros.cli', *args, '--out', str(out),
                        '--json'], cwd=REPO, env=env, capture_output=True, text=True,
                       timeout=900)
    if p.returncode != 0:
        raise RuntimeError(f'npam {" ".join(args)} exited {p.returncode}: {p.stderr.strip()}')
    return json.loads(p.stdout)


class ComputedLate(RuntimeError):
    """A replay whose estimator applied an update late: its figure depends on the load."""


def _on_time(name: str, update: dict) -> None:
    """Refuse a run whose estimator computed an update late (:class:`ComputedLate`)."""
    if update.get('late_updates', '0') != '0':
        raise ComputedLate(f'{name}: {update["late_updates"]} update(s) computed late (the '
                           'machine is too busy): run again on a quieter one')


def _eps(comparison: dict) -> str:
    return _pair(comparison['ct']['eps_avg'], comparison['cz']['eps_avg'])


DEMO_FIGURE = REPO / 'docs' / 'img' / 'demo_1003.png'
"""The README's picture of the main job: its ``models.png``."""


def demo_figures(d: dict) -> Dict[str, str]:
    """The figures of one ``npam demo --json`` run (its printed JSON ``d``)."""
    _on_time('demo', d['last_update'])
    out = {'demo_npam': _eps(d['comparison'])}
    for model, o in d['other_models'].items():
        _on_time(f'demo, model {model}', o['last_update'])
        out[f'demo_{model}'] = _eps(o['comparison'])
    out['demo_messages'] = f'{d["recorded_messages"]["/dns/wrench"]}'
    return out


def replay_figures(work: Path, domain: int, figure: Optional[Path] = None,
                   demo: bool = True) -> Dict[str, str]:
    """Run :data:`REPLAYS` over loopback DDS and read their figures.

    With ``figure``, the demo's ``models.png`` is copied there; ``demo``
    False leaves the demo out (a caller that ran it reads it with
    :func:`demo_figures`).
    """
    out = {}
    if demo:
        d = _npam(REPLAYS['demo'], work / 'demo', domain)
        if figure is not None:
            shutil.copyfile(work / 'demo' / 'models.png', figure)
        out.update(demo_figures(d))
    for name in (n for n in REPLAYS if n != 'demo'):
        r = _npam(REPLAYS[name], work / name, domain)
        _on_time(name, r['last_update'])
        out[name] = _eps(r['comparison'])
        out[f'{name}_k'] = f'{float(r["last_update"]["k"]):.3f}'
    return out


def _values(figure: str) -> List[float]:
    return [float(v) for v in figure.split('/')]


def differing(got: Dict[str, str], kept: Dict[str, str]) -> List[str]:
    """Names whose figure in ``got`` is not the one ``kept``.

    To the digit, except the :data:`REALISATIONS`, which are the same figure
    when each of their numbers is within :data:`REALISATION_TOLERANCE`.
    """
    out = []
    for name, value in got.items():
        old = kept.get(name)
        if value == old:
            continue
        if name in REALISATIONS and old is not None:
            new_v, old_v = _values(value), _values(old)
            if len(new_v) == len(old_v) and all(
                    abs(n - o) <= REALISATION_TOLERANCE for n, o in zip(new_v, old_v)):
                continue
        out.append(name)
    return sorted(out)


def render(text: str, figures: Dict[str, str]) -> Tuple[str, List[str]]:
    """``text`` with every marker's figure filled in, and the marker names with no figure."""
    unknown: List[str] = []

    def fill(m):
        if m.group(1) not in figures:
            unknown.append(m.group(1))
            return m.group(0)
        return f'<!-- fig:{m.group(1)} -->{figures[m.group(1)]}<!-- /fig -->'
    return MARKER.sub(fill, text), unknown


def markers(text: str) -> Dict[str, str]:
    """``{name: quoted text}`` of every marker (the last one of a name repeated)."""
    return {m.group(1): m.group(2) for m in MARKER.finditer(text)}


def main(argv: Optional[List[str]] = None) -> int:
    """Command line (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--replays', action='store_true',
                        help='run the replay figures again (loopback DDS)')
    parser.add_argument('--check', action='store_true',
                        help='rewrite nothing; exit 1 if a marker differs from its figure')
    parser.add_argument('--domain-id', type=int,
                        default=int(os.environ.get('ROS_DOMAIN_ID', '57')))
    args = parser.parse_args(argv)
    kept = json.loads(FIGURES.read_text()) if FIGURES.exists() else {}
    figures = dict(kept)
    figures.update(study_figures())
    if args.replays:
        with tempfile.TemporaryDirectory() as work:
            replayed = replay_figures(Path(work), args.domain_id,
                                      None if args.check else DEMO_FIGURE)
        if args.check:
            # another CPU's realisation of a vortex figure is not a stale one
            new = set(differing(replayed, kept))
            replayed = {k: v for k, v in replayed.items() if k in new}
        figures.update(replayed)
    stale = []
    for rel in FILES:
        path = REPO / rel
        text = path.read_text(encoding='utf-8')
        new, unknown = render(text, figures)
        if unknown:
            print(f'{rel}: markers without a figure: {", ".join(sorted(set(unknown)))}',
                  file=sys.stderr)
            return 1
        if new != text:
            stale.append(rel)
            if not args.check:
                path.write_text(new, encoding='utf-8')
    if figures != kept:
        stale.append(str(FIGURES.relative_to(REPO)))
        if not args.check:
            FIGURES.write_text(json.dumps(figures, indent=1, sort_keys=True) + '\n')
    if stale:
        print(('stale: ' if args.check else 'rewrote: ') + ', '.join(stale))
        return 1 if args.check else 0
    print('every quoted figure is current')
    return 0


if __name__ == '__main__':
    sys.exit(main())
