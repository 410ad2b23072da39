"""The ``pbsensor`` command group.

Commands live in their own modules (``pbsensor/cli/<name>.py``) and are imported only
when used, so ``pbsensor --help`` stays fast.  The error rule of every command: a bad
option is one of click's own exceptions (a usage error, exit status 2; an option that
belongs to another command is named as such); every :class:`PbsensorError` raised by a
command becomes one line on stderr and exit status 2 (no traceback), in the command
line's words (:mod:`pbsensor.cli.words`).  ``LazyGroup.main`` runs every command
through :func:`pbsensor.cli.safety.run`: usage errors one line too, signals, a failing
standard output, Python warnings (see there).
"""

from __future__ import annotations

import importlib

import click

from .._version import __version__
from ..errors import PbsensorError
from . import safety
from .words import in_cli_words

#: command name -> "module:attribute"
COMMANDS = {
    "locate": "pbsensor.cli.locate:locate",
    "project": "pbsensor.cli.project:project",
    "scene": "pbsensor.cli.scene:scene",
    "refine": "pbsensor.cli.refine:refine",
    "refine-rpc": "pbsensor.cli.refine_rpc:refine_rpc",
    "bundle": "pbsensor.cli.bundle:bundle",
    "simulate": "pbsensor.cli.simulate:simulate",
    "rpc": "pbsensor.cli.rpc:rpc",
    "footprint": "pbsensor.cli.footprint:footprint",
    "geoloc": "pbsensor.cli.geoloc:geoloc",
    "angles": "pbsensor.cli.angles:angles",
    "ortho": "pbsensor.cli.ortho:ortho",
    "triangulate": "pbsensor.cli.triangulate:triangulate",
    "catalog": "pbsensor.cli.catalog:catalog",
}


class LazyGroup(click.Group):
    """A group whose commands are imported on demand and whose errors are one line."""

    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        target = COMMANDS.get(name)
        if target is None:
            return None
        mod_name, attr = target.split(":")
        return safety.strict_numbers(getattr(importlib.import_module(mod_name), attr))

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        """Every error one line (:mod:`pbsensor.cli.safety`); ``standalone_mode=False``
        keeps click's own behaviour (exceptions raised to the caller)."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        return safety.run(super().main, args, prog_name, complete_var, extra)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except PbsensorError as exc:
            click.echo(f"Error: {in_cli_words(str(exc))}", err=True)
            ctx.exit(2)
        except click.NoSuchOption as exc:
            self._name_the_owner(ctx, exc)
            raise

    def _name_the_owner(self, ctx, exc: click.NoSuchOption) -> None:
        """``No such option: --plot`` -> ``... (it is an option of: pbsensor refine).``"""
        here = exc.ctx.command if exc.ctx is not None else None
        owners = [
            name
            for name in self.list_commands(ctx)
            if (cmd := self.get_command(ctx, name)) is not here
            and any(
                exc.option_name in p.opts + p.secondary_opts
                for p in cmd.params
                if isinstance(p, click.Option)
            )
        ]
        if owners:
            where = ", ".join(f"pbsensor {n}" for n in owners)
            exc.message = f"{exc.message.rstrip('.')} (it is an option of: {where})."
            exc.possibilities = None


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="pbsensor")
def cli():
    """Physical sensor model for orbiting pushbroom cameras.

    \b
    Localize image points, project ground points, write scenes, RPCs and footprints,
    refine the attitude from ground control points (refine), correct a vendor RPC
    (refine-rpc), adjust a scene (bundle).  Start with the built-in demo:
      pbsensor locate --scene demo points.csv
      pbsensor scene --preset pleiades --roll-deg 5 --pitch-deg 1 --heading-deg 192 -o s.json
    """
