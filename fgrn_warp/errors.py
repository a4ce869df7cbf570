"""The one base of every error a user's input can cause.

A bad robot file, genome file, config, run folder or command-line argument raises a
subclass of `FgrnError` whose message names the file, the item and the field. The
command line (`fgrn_warp.cli.main`) is the one place that turns it into
`error: …` and exit status 2; everything else lets it rise.
"""

from __future__ import annotations


class FgrnError(ValueError):
    """Bad user input (or a missing resource the user asked for), reported as
    `error: <message>` with exit status 2."""
