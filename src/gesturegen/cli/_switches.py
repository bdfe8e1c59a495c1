"""The stages' switches on the command line, made from the stage list
(:data:`gesturegen.generation.stages.SWITCHES`), so that every command that generates offers
the same ones with the same help."""

from __future__ import annotations

import argparse

from ..generation.stages import SWITCHES

__all__ = ["add_stage_switches", "stage_switches"]


def add_stage_switches(parser: argparse.ArgumentParser) -> None:
    """One flag per stage setting (``--no-retime``, ``--paper-smoothing``, ...); the flags of
    one stage exclude each other."""
    for switch in SWITCHES.values():
        target = parser.add_mutually_exclusive_group() if len(switch.flags) > 1 else parser
        for flag, value, text in switch.flags:
            if callable(value):                   # a flag with a value of its own, read by `value`
                target.add_argument(flag, dest=f"stage_{switch.option}", type=value, metavar="X",
                                    default=switch.default, help=text)
            else:
                target.add_argument(flag, dest=f"stage_{switch.option}", action="store_const", const=value,
                                    default=switch.default, help=text)


def stage_switches(args: argparse.Namespace) -> dict:
    """The switches' values as :func:`gesturegen.generation.generation_options` takes them."""
    return {option: getattr(args, f"stage_{option}") for option, switch in SWITCHES.items() if switch.flags}
