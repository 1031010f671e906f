"""``python -m npam_ros.cli``: the ``npam`` command."""

import sys

from npam_ros.cli.main import main

sys.exit(main())
