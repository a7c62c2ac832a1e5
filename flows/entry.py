"""The ``homerisk`` console script: Ctrl-C and SIGTERM are handled from this module's first line, before
click, the packages or Prefect are imported (one sentence, exit 130 / 143; ``flows.interrupts.starting``)."""
from flows import interrupts

interrupts.starting()


def main():
    from flows.cli import main as run  # lazy: click and the CLI only after the signal handlers (line 1)

    run()
