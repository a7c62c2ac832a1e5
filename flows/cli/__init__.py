"""The ``homerisk`` command line: a thin layer over the packages' Python APIs (DESIGN §5).

Each command group lives in its own module and is imported lazily, so that ``homerisk --help``
and quick commands do not pay for torch, OpenCV or Prefect.
"""
from __future__ import annotations

import difflib
import importlib
import sys
import warnings

import click

from flows import interrupts
from flows.cli.common import fail

# command name -> "module:attribute" of a click command or group
COMMANDS = {
    "fetch": "flows.cli.fetch:fetch",
    "ingest": "flows.cli.ingest:ingest",
    "priors": "flows.cli.priors:priors",
    "score": "flows.cli.score:score",
    "detect": "flows.cli.detect:detect",
    "annotate": "flows.cli.annotate:annotate",
    "evaluate": "flows.cli.evaluate:evaluate",
    "export": "flows.cli.export:export",
    "report": "flows.cli.report:report",
    "demo": "flows.cli.demo:demo",
    "serve": "flows.cli.serve:serve",
}


class SuggestingGroup(click.Group):
    """A group that answers a mistyped command with the closest one (``homerisk scor`` → ``score``)."""

    def resolve_command(self, ctx, args):
        name = args[0] if args else None
        if name and not name.startswith("-") and self.get_command(ctx, name) is None:
            close = difflib.get_close_matches(name, self.list_commands(ctx), n=1, cutoff=0.6)
            if close:
                ctx.fail(f"No such command '{name}' (did you mean '{close[0]}'?)")
        return super().resolve_command(ctx, args)


class LazyGroup(SuggestingGroup):
    """A group whose subcommands are imported only when used."""

    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        target = COMMANDS.get(name)
        if target is None:
            return None
        module, attr = target.split(":")
        try:
            return getattr(importlib.import_module(module), attr)
        except ModuleNotFoundError as err:  # a command whose module is not written yet
            if err.name == module:
                return None
            raise


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="homerisk")
def cli():
    """homerisk: household risk priors from accident statistics, and scene risk estimation."""


def main():
    """Run the CLI; a usage mistake is one sentence on stderr (exit 2), never a usage dump."""
    interrupts.starting()  # SIGINT / SIGTERM: one sentence, exit 130 / 143, within 2 s (at once until started)

    _warnings_as_sentences()
    try:
        interrupts.started()
        code = cli.main(prog_name="homerisk", standalone_mode=False)
    except click.UsageError as err:
        where = f"homerisk {err.ctx.command_path.partition(' ')[2]}".strip() if err.ctx else "homerisk"
        fail(f"{err.format_message().rstrip('.')}; see '{where} --help'", code=2)
    except (click.Abort, KeyboardInterrupt):
        interrupts.finish(interrupts.exit_code())
    except click.ClickException as err:
        fail(err.format_message(), code=err.exit_code)
    finally:
        interrupts.done()  # a signal during the interpreter's shutdown no longer kills a finished command
    sys.exit(code if isinstance(code, int) else 0)


def _warnings_as_sentences() -> None:
    """The loaders' ``NoDepthWarning`` (estimator.scene) is printed as ``warning: <sentence>``."""
    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if category.__name__ == "NoDepthWarning":
            click.echo(f"warning: {message}", err=True)
        else:
            default(message, category, filename, lineno, file, line)

    warnings.showwarning = show
