"""The ``lcfusion`` command line: one module per command group, registered here.

Each command module exposes ``register(subparsers)`` which adds its sub-commands with
``set_defaults(handler=...)``; a handler takes the parsed namespace and returns an exit code.
The CLI is thin: it parses, calls the application layer, and prints. Every
:class:`~lcfusion.errors.LcfusionError` becomes a one-line ``error: ...`` message and exit
code 2, never a traceback.

Who imports it: the ``lcfusion`` console script (``main``) and the end-to-end tests; command
modules import :mod:`lcfusion.app.bootstrap` and the services, never an adapter's class.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Callable, Sequence

from lcfusion.errors import LcfusionError

__all__ = ["build_parser", "main"]

#: Command modules, in the order their commands appear in ``lcfusion --help``.
COMMAND_MODULES: tuple[str, ...] = (
    "lcfusion.app.cli.localise",
    "lcfusion.app.cli.bag",
    "lcfusion.app.cli.calibrate",
    "lcfusion.app.cli.export_onnx",
    "lcfusion.app.cli.build_int8",
    "lcfusion.app.cli.detect",
    "lcfusion.app.cli.classify",
    "lcfusion.app.cli.finetune",
    "lcfusion.app.cli.ros",
    "lcfusion.app.cli.navigate",
    "lcfusion.app.cli.demo",
    "lcfusion.app.cli.evaluate",
)

Handler = Callable[[argparse.Namespace], int]


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser with every command group registered."""
    parser = argparse.ArgumentParser(
        prog="lcfusion",
        description="Laser-camera fusion: detect objects and navigate among them.",
    )
    from lcfusion import __version__

    parser.add_argument("--version", action="version", version=f"lcfusion {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lcfusion`` console script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler | None = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 1
    try:
        code = handler(args)
        sys.stdout.flush()  # a closed pipe fails here, not in the interpreter's exit
        return code
    except LcfusionError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # Whoever read stdout has gone (``| head``): stop quietly, as a killed pipe writer does.
        # stdout now points at /dev/null so that the interpreter's final flush cannot fail.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
