"""Words for what armscript says: counts with their nouns."""

from __future__ import annotations


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """'1 segment', '2 segments', '1,204 samples': ``n`` with ``noun`` in the number it takes."""
    return f"{n:,} {noun if n == 1 else plural or noun + 's'}"
