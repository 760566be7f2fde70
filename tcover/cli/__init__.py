"""The ``tcover`` command: a thin layer over the library, one module per command group.

:mod:`~tcover.cli.parser` holds every command's arguments and imports nothing of the model, so
argument errors are answered at once; :func:`main` then loads the one module that runs the
command (``info``, ``solve``, ``verify``, ``export``, ...: :data:`~tcover.cli.parser.COMMANDS`).
Bad input never produces a traceback: it is refused with one line naming what is wrong and why,
and exit status 2.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from collections.abc import Sequence

from tcover.cli.common import EXIT_BAD_INPUT, EXIT_OK, Terminated, as_option, on_sigterm
from tcover.cli.parser import COMMANDS, build_parser, check_arguments, check_negative_values
from tcover.errors import InputError

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``tcover`` command; returns the exit status (130 after Ctrl-C, 143 after
    SIGTERM: both clean up on the way out)."""
    previous_sigterm = on_sigterm()
    args = None
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        check_negative_values(argv)
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # --version, --help: printed, nothing to run
            return exc.code if isinstance(exc.code, int) else EXIT_OK
        args.argv = argv
        check_arguments(args)
        module, _, name = COMMANDS[args.command].partition(":")
        status = getattr(importlib.import_module(module), name)(args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below
        return status
    except InputError as exc:
        print(f"tcover: error: {exc if args is None else as_option(exc, args)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Terminated:
        print("tcover: terminated", file=sys.stderr)
        return 143  # 128 + SIGTERM
    except KeyboardInterrupt:
        print("tcover: interrupted", file=sys.stderr)
        return 130  # 128 + SIGINT
    except BrokenPipeError:  # the reader went away (| head): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    finally:
        if previous_sigterm is not None:
            signal.signal(signal.SIGTERM, previous_sigterm)
