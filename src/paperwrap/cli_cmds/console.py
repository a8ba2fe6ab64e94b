"""The console the commands print their tables to."""

from __future__ import annotations

import os

from rich.console import Console

LOG_WIDTH = 140  # Table I's nine columns fit without a cut header


def table_console() -> Console:
    """A rich console that keeps tables whole in logs.

    On a terminal rich uses its width. Written to a file or a pipe (`rl eval ... > log`), rich
    falls back to 80 columns and cuts Table I's headers and rows to "initi…"; there it gets
    `LOG_WIDTH` instead. A COLUMNS variable still sets the width.
    """
    probe = Console()
    if probe.is_terminal or "COLUMNS" in os.environ:
        return probe
    return Console(width=LOG_WIDTH)
