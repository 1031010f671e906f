"""What the node commands share before ``rclpy.init``: ``--help`` and one-line start-up errors.

``npam-estimator`` and ``npam-recorder`` take ROS arguments only
(``--ros-args -p NAME:=VALUE --params-file FILE ...``).  ``-h``/``--help``
before ``--ros-args`` prints the node's help and exits 0 without starting
it; a missing or malformed parameters file, and anything else rcl refuses
at initialisation, is one line on stderr and exit status 2.
"""

from __future__ import annotations

import re
import sys
from typing import Optional, Sequence

from npam_ros.io.params_file import params_file_arguments, params_file_error

HELP_FLAGS = ('-h', '--help')


def wants_help(argv: Sequence[str]) -> bool:
    """Whether ``-h`` or ``--help`` comes before any ``--ros-args`` (``argv[0]`` skipped)."""
    for a in list(argv)[1:]:
        if a == '--ros-args':
            return False
        if a in HELP_FLAGS:
            return True
    return False


def params_files_error(argv: Sequence[str]) -> Optional[str]:
    """One line on the first unusable ``--params-file`` of ``argv``, or ``None``."""
    for path in params_file_arguments(argv):
        error = params_file_error(path)
        if error:
            return error
    return None


def rcl_error_line(exc: BaseException) -> str:
    """rcl's initialisation error in one line, without its C source locations."""
    text = ' '.join(str(exc).split())
    return re.sub(r',? at [^ ,]+\.c:\d+', '', text)


def refuse(prog: str, message: str) -> int:
    """Print ``prog: error: message`` on stderr; exit status 2."""
    print(f'{prog}: error: {message}', file=sys.stderr)
    return 2
