"""``python -m werofi_cg.simulate``: the command line lives in ``werofi_cg.cli.simulate``."""

if __name__ == "__main__":
    import sys

    from werofi_cg.cli.common import run
    from werofi_cg.cli.simulate import main

    sys.exit(run(main))
