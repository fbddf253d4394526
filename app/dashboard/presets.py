"""Presets: a synergy choice saved as a small YAML file and loaded back.

A preset holds what the Synergy and Source panels choose — the synergy selection, the
unit (each finger's M/F), the number of PCs and the source — in ``presets/NAME.yaml``
(``fdms serve``'s working directory; ``DashboardConfig.presets_dir``)::

    fdms_preset: 1
    synergy: fdms:MMMFF
    unit: MMMFF
    pcs: 3
    source: sliders

A preset file is untrusted like every file: only a plain name in the presets folder
(letters, digits, ``._-``; no path, no link, a regular file), at most
``MAX_PRESET_BYTES``, YAML with exactly these keys of the right types, a unit of this
hand's fingers consistent with the synergy, a source a tab may open (``tab_source``:
a recording only from the recordings directories). Anything else is refused with one
line naming what is wrong, and nothing is changed: the file is read and checked whole
before anything is applied. Saving writes a new file next to the old one and renames
it over, so a crash never leaves half a preset.
"""

from __future__ import annotations

import errno
import os
import re
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from synergies.atomicfile import write_files
from synergies.errors import FdmsError
from synergies.textfile import load_yaml

MAX_PRESET_BYTES = 4096
MAX_PRESETS = 200  # listed; a folder with more shows the first ones by name
FORMAT = 1
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
KEYS = ("fdms_preset", "synergy", "unit", "pcs", "source")
MAX_TEXT = 500


class PresetError(FdmsError):
    """A preset name or file that cannot be used (one line, nothing changed)."""


@dataclass(frozen=True)
class Preset:
    synergy: str  # a selection: grasp, fdms:UNIT, task:NAME, phase, auto
    unit: str  # M/F per finger
    pcs: int
    source: str  # a source spec

    def to_yaml(self) -> str:
        document = {
            "fdms_preset": FORMAT,
            "synergy": self.synergy,
            "unit": self.unit,
            "pcs": self.pcs,
            "source": self.source,
        }
        return yaml.safe_dump(document, sort_keys=False, allow_unicode=True)


def check_name(name: str) -> str:
    """A preset's name, refused unless it is a plain name (it becomes NAME.yaml)."""
    name = name.strip().removesuffix(".yaml")
    if not NAME.fullmatch(name):
        shown = name[:40] + ("…" if len(name) > 40 else "")
        raise PresetError(
            f"preset name {shown!r}: use 1-64 letters, digits, '.', '_' or '-' "
            "(starting with a letter or digit)"
        )
    return name


def list_presets(directory: Path) -> list[str]:
    """The preset names in ``directory`` (regular *.yaml files, no links), sorted."""
    if not directory.is_dir():
        return []
    names = []
    for path in sorted(directory.glob("*.yaml")):
        stem = path.name.removesuffix(".yaml")
        if NAME.fullmatch(stem) and not path.is_symlink() and path.is_file():
            names.append(stem)
        if len(names) >= MAX_PRESETS:
            break
    return names


def _read_bounded(path: Path, shown: str) -> bytes:
    """The bytes of a regular file that is not a link, at most MAX_PRESET_BYTES."""
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise PresetError(f"{shown}: no such preset") from None
    except OSError as err:  # ELOOP: a link
        why = "a link, not a preset file" if err.errno == errno.ELOOP else err.strerror
        raise PresetError(f"{shown}: cannot open ({why})") from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        raise PresetError(f"{shown}: not a regular file")
    with os.fdopen(fd, "rb") as stream:
        if info.st_size > MAX_PRESET_BYTES:
            raise PresetError(
                f"{shown}: {info.st_size} bytes, a preset is at most {MAX_PRESET_BYTES}"
            )
        data = stream.read(MAX_PRESET_BYTES + 1)
    if len(data) > MAX_PRESET_BYTES:
        raise PresetError(f"{shown}: larger than {MAX_PRESET_BYTES} bytes")
    return data


def parse_preset(data: bytes, shown: str, fingers: Sequence[str], max_pcs: int) -> Preset:
    """Check a preset document whole; one-line PresetError naming what is wrong."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise PresetError(f"{shown}: not UTF-8 text") from None
    # thousands of nested brackets fit in 4 KB: load_yaml makes that one line too
    document = load_yaml(text, lambda problem: PresetError(f"{shown}: {problem}"))
    if not isinstance(document, dict):
        raise PresetError(f"{shown}: expected a mapping of {', '.join(KEYS)}")
    keys = [str(k) for k in document]
    unknown = [k for k in keys if k not in KEYS]
    missing = [k for k in KEYS if k not in document]
    if unknown or missing:
        what = f"unknown key {unknown[0][:40]!r}" if unknown else f"missing key {missing[0]!r}"
        raise PresetError(f"{shown}: {what} (a preset has {', '.join(KEYS)})")
    if document["fdms_preset"] != FORMAT:
        raise PresetError(f"{shown}: fdms_preset must be {FORMAT}")
    for key in ("synergy", "unit", "source"):
        value = document[key]
        if not isinstance(value, str) or not value or len(value) > MAX_TEXT or "\0" in value:
            raise PresetError(f"{shown}: {key} must be a non-empty text of at most {MAX_TEXT}")
    pcs = document["pcs"]
    if not isinstance(pcs, int) or isinstance(pcs, bool) or not 0 <= pcs <= max_pcs:
        raise PresetError(f"{shown}: pcs must be a whole number 0..{max_pcs}")
    unit = document["unit"]
    if len(unit) != len(fingers) or set(unit) - {"M", "F"}:
        raise PresetError(
            f"{shown}: unit {unit[:20]!r} must be one M or F per finger ({', '.join(fingers)})"
        )
    synergy = document["synergy"]
    implied = "M" * len(fingers) if synergy == "grasp" else synergy.removeprefix("fdms:")
    if (synergy == "grasp" or synergy.startswith("fdms:")) and implied != unit:
        raise PresetError(f"{shown}: synergy {synergy[:40]} does not have unit {unit}")
    return Preset(synergy, unit, pcs, document["source"])


def load_preset(directory: Path, name: str, fingers: Sequence[str], max_pcs: int) -> Preset:
    name = check_name(name)
    shown = f"presets/{name}.yaml"
    return parse_preset(_read_bounded(directory / f"{name}.yaml", shown), shown, fingers, max_pcs)


def save_preset(directory: Path, name: str, preset: Preset) -> Path:
    """Write ``directory/NAME.yaml`` (replacing a regular file of that name, never a
    link) all or none, by ``write_files``: made beside it and renamed over."""
    name = check_name(name)
    path = directory / f"{name}.yaml"
    shown = f"presets/{name}.yaml"
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise PresetError(f"{shown} exists and is not a preset file")

    def error(message: str) -> PresetError:
        # The tab knows the file as presets/NAME.yaml, never by a server path (a reason
        # naming the folder or one above it, "directory /srv/x does not exist").
        reason = message.removeprefix(f"cannot write {path}: ")
        if os.sep in reason:
            reason = "the presets folder cannot be written"
        return PresetError(f"cannot save {shown}: {reason}")

    def write(temporary: Path) -> None:
        temporary.write_text(preset.to_yaml(), encoding="utf-8")

    write_files([(path, write)], refused=error, failed=error, make_dirs=True)
    return path
