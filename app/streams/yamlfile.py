"""Reading and writing the YAML config files of the streams (calibration, retargeting)."""

from __future__ import annotations

from pathlib import Path

import yaml

from synergies.textfile import read_yaml_file


def read_yaml(path: Path, error: type[Exception]) -> object:
    """The parsed document; ``error`` (an FdmsError subclass) with one line if it is not
    YAML, ``InputFileError`` if it is not a small regular file (``/dev/zero``, a FIFO)."""
    return read_yaml_file(path, lambda problem: error(f"{path}: {problem}"))


def check_keys(
    data: dict[str, object], valid: tuple[str, ...], where: object, error: type[Exception]
) -> None:
    """``error`` naming the first key of ``data`` that is not one of ``valid``, and them."""
    unknown = sorted(set(data) - set(valid), key=str)
    if unknown:
        raise error(f"{where}: unknown key {unknown[0]!r}; valid: {', '.join(valid)}")


def write_yaml(path: Path, header: str, document: dict[str, object]) -> Path:
    """Write ``document`` behind a one-line ``# header`` comment that says what the file is."""
    path.write_text(
        f"# {header}\n" + yaml.safe_dump(document, sort_keys=False, default_flow_style=None)
    )
    return path
