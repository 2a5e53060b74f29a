"""``python -m werofi_cg.demo``: the command line lives in ``werofi_cg.cli.demo``."""

if __name__ == "__main__":
    import sys

    from werofi_cg.cli.common import run
    from werofi_cg.cli.demo import main

    sys.exit(run(main))
