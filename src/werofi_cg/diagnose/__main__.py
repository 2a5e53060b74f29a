"""``python -m werofi_cg.diagnose``: the command line lives in ``werofi_cg.cli.diagnose``."""

import sys

from werofi_cg.cli.common import run
from werofi_cg.cli.diagnose import main

sys.exit(run(main))
