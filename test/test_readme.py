"""The README as a newcomer uses it: its figures are current and its commands run as shown.

* Every figure the README (and ``bags/README.md``, ``docs/extended_model.md``)
  quotes sits between ``<!-- fig:NAME -->`` markers and equals what
  ``scripts/readme_figures.py`` computes (study figures from the generated
  reports, replay figures from ``docs/readme_figures.json``; slow: the
  replays are run again).
* Every ``npam`` example of the README runs on the bundled data and exits 0
  (thresholds included), and the by-hand recipe of three nodes records
  every message of the bag.
"""

import json
import os
from pathlib import Path
import re
import shlex
import signal
import subprocess
import sys

import pytest

from npam_ros.cli.main import main
from npam_ros.io.bag import BagReader

from _process_support import load_script, REPO, ros_env

README = Path(REPO) / 'README.md'
figures = load_script('readme_figures')


def bash_block(after: str) -> list:
    """The command lines of the first ```bash block after the line holding ``after``.

    Continuation lines are joined, comments dropped.
    """
    lines = README.read_text(encoding='utf-8').splitlines()
    i = next(n for n, ln in enumerate(lines) if after in ln)
    start = next(n for n in range(i, len(lines)) if lines[n].startswith('```bash'))
    end = next(n for n in range(start + 1, len(lines)) if lines[n].startswith('```'))
    text = '\n'.join(lines[start + 1:end]).replace('\\\n', ' ')
    return [re.sub(r'\s+#.*$', '', ln).strip() for ln in text.splitlines() if ln.strip()]


def npam_args(line: str, out: Path) -> list:
    """``.venv/bin/npam ARGS`` → ARGS, with ``out/`` redirected to ``out``."""
    argv = shlex.split(line)
    assert argv[0] == '.venv/bin/npam', line
    return [str(out / a[4:]) if a.startswith('out/') else a for a in argv[1:]]


def test_every_quoted_figure_equals_its_source(capsys):
    """A report regenerated without the README, or a figure edited by hand, fails here."""
    assert figures.main(['--check']) == 0, capsys.readouterr()
    kept = json.loads(figures.FIGURES.read_text())
    for name, value in figures.study_figures().items():
        assert kept[name] == value, name
    quoted = {}
    for rel in figures.FILES:
        quoted.update(figures.markers((Path(REPO) / rel).read_text(encoding='utf-8')))
    assert set(quoted) <= set(kept)
    assert {'demo_npam', 'demo_extended', 'demo_vortex', 'k08_extended', 'k08_vortex',
            'k08_table', 'npam_dns', 'vortex_loco'} <= set(quoted)


def test_only_the_vortex_figures_are_realisations():
    """Another CPU's vortex figure within the tolerance is the same figure; no other one is."""
    kept = {'demo_npam': '0.551 / 0.911', 'demo_vortex': '0.134 / 0.325', 'demo_messages': '1603'}
    tol = figures.REALISATION_TOLERANCE
    assert figures.differing(dict(kept), kept) == []
    assert figures.differing({'demo_vortex': f'{0.134 + tol - 1e-3:.3f} / 0.325'}, kept) == []
    assert figures.differing({'demo_vortex': f'0.134 / {0.325 + tol + 1e-3:.3f}'},
                             kept) == ['demo_vortex']
    assert figures.differing({'demo_npam': '0.552 / 0.911', 'demo_messages': '1602'},
                             kept) == ['demo_messages', 'demo_npam']
    assert figures.differing({'k08_vortex': '0.246 / 0.588'}, kept) == ['k08_vortex']  # no record
    assert {'demo_vortex', 'k08_vortex'} <= figures.REALISATIONS
    assert not figures.REALISATIONS & {'demo_npam', 'demo_extended', 'k08_extended', 'npam_dns'}


def test_the_figure_markers_render():
    text = 'a <!-- fig:x -->old<!-- /fig --> b <!-- fig:y -->1<!-- /fig -->'
    assert figures.render(text, {'x': 'new', 'y': '1'}) == (
        'a <!-- fig:x -->new<!-- /fig --> b <!-- fig:y -->1<!-- /fig -->', [])
    assert figures.render(text, {'x': 'new'})[1] == ['y']
    assert figures.markers(text) == {'x': 'old', 'y': '1'}


EXAMPLES = bash_block('## The `npam` command')


@pytest.mark.parametrize('line', [ln for ln in EXAMPLES if '--model vortex' not in ln])
def test_every_npam_example_runs_on_the_bundled_data(line, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    if ' compare ' in line:   # it compares a predict --csv of the same block: make that first
        assert main(npam_args(next(ln for ln in EXAMPLES if '--csv out/' in ln),
                              tmp_path)) == 0
    assert main(npam_args(line, tmp_path)) == 0, capsys.readouterr()


@pytest.mark.slow
@pytest.mark.parametrize('line', [ln for ln in EXAMPLES if '--model vortex' in ln])
def test_the_vortex_example_runs(line, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    assert main(npam_args(line, tmp_path)) == 0, capsys.readouterr()


@pytest.mark.dds
@pytest.mark.slow
def test_the_replay_test_example_passes_its_thresholds(tmp_path):
    (line,) = bash_block('### Replay tests for your own bags')
    env = ros_env(83)
    p = subprocess.run([sys.executable, '-m', 'npam_ros.cli', *npam_args(line, tmp_path),
                        '--out', str(tmp_path / 'run')], cwd=REPO, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and 'npam: PASS' in p.stdout, p.stdout + p.stderr


@pytest.mark.dds
@pytest.mark.slow
def test_the_by_hand_recipe_records_every_message(tmp_path):
    """The README's three nodes by hand: every message of the bag and a wrench per sample."""
    lines = bash_block('<!-- recipe: by-hand -->')
    assert lines[0].startswith('export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST')
    est, rec, replay = (shlex.split(ln.rstrip('&').strip()) for ln in lines[1:4])
    assert lines[4].startswith('kill -INT')
    bindir = os.path.dirname(sys.executable)
    out = tmp_path / 'by_hand'

    def command(argv):
        exe = os.path.join(bindir, os.path.basename(argv[0]))   # .venv/bin/npam-...
        return [exe] + [a.replace('output:=out/by_hand', f'output:={out}') for a in argv[1:]]
    env = ros_env(84)
    logs = [open(tmp_path / f'{n}.log', 'w') for n in ('estimator', 'recorder')]
    procs = [subprocess.Popen(command(argv), env=env, cwd=REPO, stdout=log,
                              stderr=subprocess.STDOUT) for argv, log in zip((est, rec), logs)]
    try:
        played = subprocess.run(command(replay), env=env, cwd=REPO, capture_output=True,
                                text=True, timeout=120)
        assert played.returncode == 0, played.stdout + played.stderr
    finally:
        for p in reversed(procs):       # kill -INT %2 %1: the recorder first
            p.send_signal(signal.SIGINT)
            p.wait(30)
    counts = {t.name: t.message_count for t in BagReader(out).topics.values()}
    source = {t.name: t.message_count
              for t in BagReader(Path(REPO) / 'bags' / 'case_1003.mcap').topics.values()}
    assert source == {'/plunge_state': 1605, '/pitch_state': 1605, '/dns/wrench': 1603}
    assert all(counts[t] == n for t, n in source.items()), counts
    assert counts['/wrench'] == 1605, counts


@pytest.mark.dds
@pytest.mark.slow
def test_the_replay_figures_reproduce(tmp_path):
    """The replays behind the quoted figures, run again: the same figures.

    To the digit, but for the vortex model's (another CPU computes another
    realisation of its chaotic wake: within ``REALISATION_TOLERANCE``).

    The demo's figures are checked on the demo run of
    ``test_pipeline.py::test_demo_pipeline_equals_offline_library_and_compares_with_dns``.
    """
    kept = json.loads(figures.FIGURES.read_text())
    got = figures.replay_figures(tmp_path, 85, demo=False)   # a late update fails here
    assert figures.differing(got, kept) == [], (got, kept)
