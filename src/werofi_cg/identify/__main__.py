"""``python -m werofi_cg.identify``: the command line lives in ``werofi_cg.cli.identify``."""

import sys

from werofi_cg.cli.common import run
from werofi_cg.cli.identify import main

if __name__ == "__main__":  # not in the spawned workers of --multistart/--bootstrap, which import this module
    sys.exit(run(main))
