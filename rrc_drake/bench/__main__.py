"""``python -m rrc_drake.bench`` = ``rrc-drake bench`` (without ``--force``)."""

import sys

from rrc_drake.bench.runner import main

sys.exit(main())
