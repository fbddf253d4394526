"""A YAML value whose full repr never ends: a "billion laughs" alias tree, for tests
that a value read from a file is shown cut short in an error."""

from __future__ import annotations


def billion_laughs() -> str:
    """A flow list whose full repr has 10**9 leaves (nine levels of ten aliases)."""
    levels = ["&a0 [" + ", ".join(["x"] * 10) + "]"]
    levels += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    return "[" + ", ".join(levels) + "]"
