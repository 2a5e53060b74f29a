"""``python -m werofi_cg.synth``: the command line lives in ``werofi_cg.cli.synth``."""

if __name__ == "__main__":
    import sys

    from werofi_cg.cli.common import run
    from werofi_cg.cli.synth import main

    sys.exit(run(main))
