"""``python -m werofi_cg.effect``: the command line lives in ``werofi_cg.cli.effect``."""

if __name__ == "__main__":
    import sys

    from werofi_cg.cli.common import run
    from werofi_cg.cli.effect import main

    sys.exit(run(main))
