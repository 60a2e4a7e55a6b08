"""Does `ea-nav scan-choice` predict the closed loop? Per Table 5 cell, each checkpoint's change
against r11 in the screen (scan_choice/*.md) beside its change in closed-loop route match (the
episode CSVs), on the 720 fresh episodes of reports/fresh_worlds/. Run from the repository root:
    .venv/bin/python reports/tried_scan_views/proxy_vs_closed_loop.py
"""

import csv

import numpy as np

HERE = 'reports/tried_scan_views'
R14 = 'candidates/r14/fresh_worlds'
RUNS = [  # name, scan-choice table, closed-loop episode CSV
    ('r14', f'{HERE}/scan_choice/r14.md', f'{R14}/table5_embodiment_episodes.csv'),
    ('r15', f'{HERE}/scan_choice/r15.md', f'{HERE}/r15/table5_embodiment_episodes.csv'),
    ('r15b', f'{HERE}/scan_choice/r15b.md', f'{HERE}/r15b/table5_embodiment_episodes.csv'),
    ('soup4', f'{HERE}/scan_choice/soup4.md', 'reports/tried_soup/table5_embodiment_episodes.csv'),
]


def screen(path):
    out = {}
    for line in open(path):
        cells = [c.strip() for c in line.split('|')[1:-1]]
        if len(cells) >= 5 and cells[0] in ('turtlebot4', 'go2'):
            out[tuple(cells[:3])] = float(cells[4].split()[0])
    return out


def closed_loop(path):
    cells = {}
    for row in csv.DictReader(open(path)):
        key = (row['robot'], row['world'], row['size'])
        cells.setdefault(key, []).append(row['route_match'] == 'True')
    return {k: 100.0 * float(np.mean(v)) for k, v in cells.items()}


base_s = screen(f'{HERE}/scan_choice/r11.md')
base_c = closed_loop('reports/fresh_worlds/table5_embodiment_episodes.csv')
xs, ys = [], []
for name, table, episodes in RUNS:
    s, c = screen(table), closed_loop(episodes)
    dx = [s[k] - base_s[k] for k in base_s]
    dy = [c[k] - base_c[k] for k in base_s]
    xs += dx
    ys += dy
    big = [(a, b) for a, b in zip(dx, dy, strict=True) if abs(b) >= 15]
    same = sum(np.sign(a) == np.sign(b) for a, b in big)
    print(
        f'{name}: correlation of the 18 cell changes {np.corrcoef(dx, dy)[0, 1]:+.2f}; '
        f'same sign in {same} of the {len(big)} cells the closed loop moved by >= 15 pp'
    )
print(f'all {len(xs)} cell changes: correlation {np.corrcoef(xs, ys)[0, 1]:+.2f}')
