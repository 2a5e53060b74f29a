"""``python -m werofi_cg.build``: the command line lives in ``werofi_cg.cli.build``."""

if __name__ == "__main__":
    import sys

    from werofi_cg.cli.build import main
    from werofi_cg.cli.common import run

    sys.exit(run(main))
