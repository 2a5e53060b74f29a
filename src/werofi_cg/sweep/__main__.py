"""``python -m werofi_cg.sweep``: the command line lives in ``werofi_cg.cli.sweep``."""

if __name__ == "__main__":
    import sys

    from werofi_cg.cli.common import run
    from werofi_cg.cli.sweep import main

    sys.exit(run(main))
