"""Reading and writing the YAML config files of the streams (calibration, retargeting)."""

from __future__ import annotations

from pathlib import Path

import yaml

from synergies.textfile import read_text_file


def read_yaml(path: Path, error: type[Exception]) -> object:
    """The parsed document; ``error`` (an FdmsError subclass) with one line if it is not
    YAML, ``InputFileError`` if it is not a small regular file (``/dev/zero``, a FIFO)."""
    text = read_text_file(path)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise error(f"{path}: not valid YAML ({str(err).splitlines()[0]})") from None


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
