"""``python -m werofi_cg.design``: the command line lives in ``werofi_cg.cli.design``."""

import sys

from werofi_cg.cli.common import run
from werofi_cg.cli.design import main

sys.exit(run(main))
