"""``python -m werofi_cg.dataset check DIR``: the command line lives in ``werofi_cg.cli.dataset``."""

if __name__ == "__main__":
    import sys

    from werofi_cg.cli.common import run
    from werofi_cg.cli.dataset import main

    sys.exit(run(main))
