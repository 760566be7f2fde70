"""The instance and solution files a command reads together (``verify``, ``export``, ``plot``)."""

from __future__ import annotations

import argparse

from tcover.errors import InputError
from tcover.formats.files import input_problem
from tcover.formats.instance import read_instance, read_text
from tcover.formats.solution import read_solution
from tcover.formats.validate import load_json


def format_of(path: str) -> str | None:
    """The ``format`` a JSON file states, or ``None`` (unreadable, not JSON, no format); only
    regular files are opened."""

    if input_problem(path) is not None:
        return None
    try:
        data = load_json(read_text(path), str(path))
    except InputError:
        return None
    value = data.get("format") if isinstance(data, dict) else None
    return value if isinstance(value, str) else None


def read_pair(args: argparse.Namespace, command: str):
    """The instance and solution of ``tcover COMMAND INSTANCE SOLUTION``; the two files given
    the other way round are refused saying so."""
    try:
        instance = read_instance(args.instance)
    except InputError:
        first, second = format_of(args.instance), format_of(args.solution)
        if (first or "").startswith("tcover-solution/") and \
                (second or "").startswith("tcover-instance/"):
            raise InputError(command, f"the two files are swapped: {args.instance} is a "
                             f"solution and {args.solution} an instance; write tcover "
                             f"{command} {args.solution} {args.instance}") from None
        raise
    return instance, read_solution(args.solution)
