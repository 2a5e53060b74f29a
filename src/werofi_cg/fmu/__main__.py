"""``python -m werofi_cg.fmu``: the command line lives in ``werofi_cg.cli.fmu``."""

if __name__ == "__main__":
    import sys

    from werofi_cg.cli.common import run
    from werofi_cg.cli.fmu import main

    sys.exit(run(main))
