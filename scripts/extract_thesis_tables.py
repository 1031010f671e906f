#!/usr/bin/env python3
"""Extract the thesis's per-case tables into the package's default data.

Reads the Markdown rendering of the thesis (E. Morales Tirado, *Aerodynamic
models for high-amplitude, low Reynolds flapping airfoils*, BSc thesis,
UC3M; ``shared/seeds/000_82181d957d2517d3.txt``) and writes

* ``npam_ros/data/thesis_constants.csv`` — tables 3.3, 3.5, 3.7, 3.8, 3.11,
  3.12 (one row per case);
* ``npam_ros/data/thesis_statistics.csv`` — tables 3.2, 3.4, 3.6, 3.9,
  3.13, 3.14 and 4.1–4.8 (ε_avg, ε_max, σ per case).

The output is committed; this script documents where every number came
from and can be rerun to check it: ``python scripts/extract_thesis_tables.py SEED``.
"""

import csv
import re
import sys
from pathlib import Path

CONSTANT_TABLES = {  # caption number -> column names for the two value columns
    '3.3': ('k1', 'k2'),
    '3.5': ('cl_pos', 'cl_neg'),
    '3.7': ('k1_cl2', 'k2_cl2'),
    '3.8': ('cd_cl2_pos', 'cd_cl2_neg'),
    '3.11': ('cd_pos', 'cd_neg'),
    '3.12': ('e_pos', 'e_neg'),
}
STAT_TABLES = {
    '3.2': 'Cl = 2 pi alpha_eff',
    '3.4': 'Cd = K1 + K2 alpha_eff^2',
    '3.6': 'Cl = constant',
    '3.9': 'Cd = K1 + K2 Cl^2',
    '3.13': 'E = constant',
    '3.14': 'E = Cl_const / Cd(alpha_eff^2)',
    '4.1': 'Option 1, E = constant, Ct',
    '4.2': 'Option 1, E = constant, Cz',
    '4.3': 'Option 1, E = Cl/Cd(alpha^2), Ct',
    '4.4': 'Option 1, E = Cl/Cd(alpha^2), Cz',
    '4.5': 'Option 2, E = constant, Ct',
    '4.6': 'Option 2, E = constant, Cz',
    '4.7': 'Option 2, E = Cl/Cd(alpha^2), Ct',
    '4.8': 'Option 2, E = Cl/Cd(alpha^2), Cz',
}
ROW = re.compile(r'^\|(.*)\|\s*$')


def tables(text):
    """Yield (caption number, list of data rows) for every Markdown table."""
    rows = []
    for line in text.splitlines():
        m = ROW.match(line.strip())
        if m:
            cells = [c.strip() for c in m.group(1).split('|')]
            if cells and re.fullmatch(r'\d{4}\*?', cells[0]):
                rows.append(cells)
            continue
        cap = re.match(r'^Table (\d\.\d+):', line.strip())
        if cap and rows:
            yield cap.group(1), rows
            rows = []
        elif line.strip() and not cap:
            if rows and not line.strip().startswith('Table'):
                # a table is always followed by its caption after at most blank lines
                pass


def main(seed):
    """Extract the tables from the thesis text at ``seed`` into ``npam_ros/data``."""
    text = Path(seed).read_text(encoding='utf-8')
    constants, stats = {}, []
    for number, rows in tables(text):
        if number in CONSTANT_TABLES:
            a, b = CONSTANT_TABLES[number]
            for r in rows:  # two cases per row: case, a, b, case, a, b
                for i in range(0, len(r), 3):
                    case = r[i].rstrip('*')
                    constants.setdefault(case, {})[a] = float(r[i + 1])
                    constants.setdefault(case, {})[b] = float(r[i + 2])
        elif number in STAT_TABLES:
            for r in rows:
                stats.append((number, STAT_TABLES[number], r[0].rstrip('*'),
                              float(r[1]), float(r[2]), float(r[3])))
    out = Path(__file__).resolve().parent.parent / 'npam_ros' / 'data'
    cols = [c for pair in CONSTANT_TABLES.values() for c in pair]
    with open(out / 'thesis_constants.csv', 'w', newline='') as f:
        f.write('# Per-case constants of the NPAM thesis (E. Morales Tirado, UC3M BSc thesis),\n'
                '# tables 3.3 (k1,k2), 3.5 (cl_pos,cl_neg), 3.7 (k1_cl2,k2_cl2), 3.8 (cd_cl2_*),\n'
                '# 3.11 (cd_pos,cd_neg), 3.12 (e_pos,e_neg). Fitted by the thesis to its 2-D DNS\n'
                '# (NACA 0012, Re 1000, k 1.41, h0/c 1, theta0 30 deg). Extracted by\n'
                '# scripts/extract_thesis_tables.py. theta_m_deg, phi_deg from table 3.1.\n')
        w = csv.writer(f)
        w.writerow(['case', 'theta_m_deg', 'phi_deg', 'periodic'] + cols)
        for case in sorted(constants):
            tm = int(case[:2])
            phi = 30 + 20 * int(case[2:])
            periodic = case not in {'0000', '1005', '2000', '2001', '2002', '2003', '2004',
                                    '2005'}
            w.writerow([case, tm, phi, int(periodic)] + [constants[case][c] for c in cols])
    with open(out / 'thesis_statistics.csv', 'w', newline='') as f:
        f.write('# Error statistics of |model - DNS| from the NPAM thesis (E. Morales Tirado,\n'
                '# UC3M BSc thesis): tables 3.2-3.14 (coefficient models) and 4.1-4.8 (NPAM Ct,\n'
                '# Cz). Extracted by scripts/extract_thesis_tables.py.\n')
        w = csv.writer(f)
        w.writerow(['table', 'quantity', 'case', 'eps_avg', 'eps_max', 'sigma'])
        w.writerows(stats)
    print(f'{len(constants)} cases, {len(stats)} statistics rows')


if __name__ == '__main__':
    main(sys.argv[1] if len(sys.argv) > 1 else '../shared/seeds/000_82181d957d2517d3.txt')
