"""``python -m werofi_cg.compare``: the command line lives in ``werofi_cg.cli.compare``."""

if __name__ == "__main__":
    import sys

    from werofi_cg.cli.common import run
    from werofi_cg.cli.compare import main

    sys.exit(run(main))
