"""ROS 2 parameters files (``--params-file``), checked before any node starts.

A parameters file is YAML: node names (``/**`` matches any node) mapping to
``ros__parameters``, a mapping of parameter names to values::

    /**:
      ros__parameters:
        u_inf: 0.5

rcl reads the file when a node starts and, on any problem, fails with a
long message; :func:`params_file_error` says in one line what is wrong
with a file (missing, not YAML, not that layout) and
:func:`params_file_arguments` finds the files given on a ROS command line.
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Sequence

import yaml

LAYOUT = 'allowed <node name or /**>: {ros__parameters: {name: value, ...}}'
"""The layout a parameters file must have, as said in every error about it."""


def params_file_arguments(argv: Sequence[str]) -> List[str]:
    """The files of every ``--params-file FILE`` in the ROS arguments of ``argv``."""
    out: List[str] = []
    in_ros = False
    args = list(argv)
    for i, a in enumerate(args):
        if a == '--ros-args':
            in_ros = True
        elif a == '--':
            in_ros = False
        elif in_ros and a == '--params-file' and i + 1 < len(args):
            out.append(args[i + 1])
    return out


def params_file_error(path) -> Optional[str]:
    """One line saying why ``path`` is not a usable parameters file, or ``None``."""
    p = Path(path)
    if not p.is_file():
        return (f'--params-file {path}: no such file' if not p.exists()
                else f'--params-file {path}: not a file')
    try:
        text = p.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as exc:
        return f'--params-file {path}: cannot be read: {exc}'
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        return f'--params-file {path}: not valid YAML: {problem}{where}'
    if not isinstance(data, dict) or not data:
        return f'--params-file {path}: {type(data).__name__} at the top is invalid: {LAYOUT}'
    for node, body in data.items():
        if not _node_entry(body):
            return (f'--params-file {path}: node {node!r} has no ros__parameters mapping: '
                    f'{LAYOUT}')
    return None


def _node_entry(body) -> bool:
    """A node's ``ros__parameters``, or a namespace level of node entries (rcl nests them)."""
    if not isinstance(body, dict) or not body:
        return False
    if 'ros__parameters' in body:
        return isinstance(body['ros__parameters'], dict)
    return all(_node_entry(v) for v in body.values())
