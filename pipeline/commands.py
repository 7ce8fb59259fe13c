"""Sub-commands of the CLI beyond ``bench`` (perceive, imitate, score, batch).

Each handler parses nothing itself: it receives the argparse namespace, calls
the Python API and prints.
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the stage commands to the ``fluidhand`` parser."""
