"""Which options each mode of ``fdms evaluate`` takes, checked before any work.

``fdms evaluate`` is six commands behind one parser: the paper's figures (no mode
flag), ``--trials N`` (with ``--resume``), ``--compare A B``, ``--auto``,
``--sensitivity`` and ``--analysis``. An option the chosen mode does not read is
refused (one line, exit 2) rather than dropped: ``--sensitivity --pcs 2`` or
``--seed 5`` without ``--trials`` would otherwise run for minutes on settings the user
did not ask for. ``--task``, ``--demos`` and ``--seed`` have no argparse default for
that reason (a default cannot be told from a value typed); :func:`check_mode` fills
them in once the mode is known.
"""

from __future__ import annotations

import argparse

from synergies.errors import FdmsError

# The mode flags, in the order a conflict names them.
MODE_FLAGS: tuple[tuple[str, str], ...] = (
    ("compare", "--compare"),
    ("trials", "--trials"),
    ("auto", "--auto"),
    ("sensitivity", "--sensitivity"),
    ("analysis", "--analysis"),
)
FIGURES = "figures"  # no mode flag: the paper's success-rate figures
# Every option that some mode does not take (--format: all take it), by dest.
OPTIONS: dict[str, str] = {
    "task": "--task",
    "demos": "--demos",
    "pcs": "--pcs",
    "workers": "--workers",
    "output": "-o",
    "no_sim": "--no-sim",
    "seed": "--seed",
    "store": "--store",
    "resume": "--resume",
    "ray": "--ray",
}
USES: dict[str, frozenset[str]] = {
    "compare": frozenset(),  # two stores' records: nothing runs, nothing is written
    # Trial i replays evaluation demo i mod 10: no --demos.
    "trials": frozenset({"task", "pcs", "workers", "output", "seed", "store", "resume", "ray"}),
    "auto": frozenset({"task", "demos", "pcs", "workers", "output", "no_sim"}),
    # The raw demos and the paper's key lines at its k: no --pcs.
    "sensitivity": frozenset({"task", "demos", "workers", "output"}),
    "analysis": frozenset({"task", "demos", "workers", "output"}),
    FIGURES: frozenset({"task", "demos", "pcs", "workers", "output"}),
}


def _given(args: argparse.Namespace, dest: str) -> bool:
    value = getattr(args, dest)
    return value is not None and value is not False


def _shown(args: argparse.Namespace, dest: str, flag: str) -> str:
    value = getattr(args, dest)
    if value is True:
        return flag
    if isinstance(value, list):
        return " ".join([flag, *map(str, value)])
    return f"{flag} {value}"


def _listed(items: list[str]) -> str:
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} and {items[-1]}"


def check_mode(args: argparse.Namespace, defaults: dict[str, object]) -> str:
    """The mode ``args`` ask for, after refusing two modes at once and any option the
    mode does not use; then ``defaults`` fill the options not given."""
    modes = [(mode, _shown(args, mode, flag)) for mode, flag in MODE_FLAGS if _given(args, mode)]
    if len(modes) > 1:
        raise FdmsError(f"{_listed([shown for _, shown in modes])} are separate modes; give one")
    mode = modes[0][0] if modes else FIGURES
    if mode == FIGURES and args.resume:
        raise FdmsError("--resume needs --trials N (and the sweep's --seed)")
    unused = [dest for dest in OPTIONS if _given(args, dest) and dest not in USES[mode]]
    if unused:
        items = [_shown(args, dest, OPTIONS[dest]) for dest in unused]
        if mode == FIGURES:
            # Say which mode each one belongs to: the user likely forgot that flag.
            items = [
                f"{item} (for {'/'.join(f for m, f in MODE_FLAGS if dest in USES[m])})"
                for item, dest in zip(items, unused, strict=True)
            ]
            raise FdmsError(
                "the paper's figures (no --trials/--compare/--auto/--sensitivity/--analysis) "
                f"take no {_listed(items)}"
            )
        raise FdmsError(f"{modes[0][1]} takes no {_listed(items)}")
    for dest, value in defaults.items():
        if getattr(args, dest) is None:
            setattr(args, dest, value)
    return mode
