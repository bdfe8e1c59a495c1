"""The ``gesturegen`` command line: a thin layer that parses arguments and calls the library.

Each sub-command lives in its own module here (``gesturegen/cli/<name>.py``) and defines
``register(subparsers)``, which adds its parser and sets ``func`` to a function
``run(args) -> int``. Errors of the library (:class:`gesturegen.GestureGenError`) and of the
operating system become one line ``error: <file>: <what is wrong>`` and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .._version import __version__
from ..errors import GestureGenError

# Sub-commands in the order ``gesturegen --help`` lists them; each is a module of this
# package (a missing one is a broken installation and fails loudly). The commands' modules
# import the library inside ``run`` so that ``gesturegen --help`` starts fast.
COMMANDS = (
    "generate",
    "retarget",
    "render",
    "mirror",
    "prepare",
    "train",
    "evaluate",
    "evaluate_speech",
    "study",
    "serve",
    "view",
    "info",
    "plot_prosody",
)

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse with the project's one-line error format instead of usage + message."""

    def error(self, message: str):  # noqa: D102 - argparse API
        sys.stderr.write(f"error: {self.prog}: {message}\n")
        raise SystemExit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="gesturegen", description="Speech-driven arm gestures for virtual humans.")
    parser.add_argument("--version", action="version", version=f"gesturegen {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except GestureGenError as exc:
        where = exc.path if exc.path is not None else args.command
        sys.stderr.write(f"error: {where}: {exc.message}\n")
        return EXIT_USAGE
    except OSError as exc:
        where = exc.filename if exc.filename is not None else args.command
        sys.stderr.write(f"error: {where}: {exc.strerror or exc}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write(f"error: {args.command}: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
