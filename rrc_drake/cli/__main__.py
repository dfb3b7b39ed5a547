"""``python -m rrc_drake.cli``: the same as ``rrc-drake``."""

import sys

from rrc_drake.cli.main import main

sys.exit(main())
