"""The "did you mean ...?" hint of every error about an unknown name."""

from __future__ import annotations

import difflib


def did_you_mean(name, options):
    """``"; did you mean 'x'?"`` for the closest of ``options``, or ``""`` when none is close."""
    close = difflib.get_close_matches(str(name), list(options), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""
