"""``python -m rrc_drake.sweep SWEEP.yaml --out DIR ...`` (the same as ``rrc-drake sweep``)."""

import sys

from rrc_drake.sweep.cli import main

sys.exit(main())
