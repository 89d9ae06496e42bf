"""``python -m gazelog``: the same as the ``gazelog`` command."""

import sys

from gazelog.cli import main

sys.exit(main())
