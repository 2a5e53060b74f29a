"""``python -m werofi_cg.identify``: the command line lives in ``werofi_cg.cli.identify``."""

import sys

from werofi_cg.cli.common import run
from werofi_cg.cli.identify import main

sys.exit(run(main))
