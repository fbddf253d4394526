"""Reading the arrays of a NumPy ``.npz`` or MATLAB ``.mat`` file the user named.

Such a file can claim more than it holds: a 233 kB ``.npz`` whose deflated member
declares 855 MB of zeros makes ``np.load`` decompress (and hold) all of it. So the file
is opened as :func:`~synergies.textfile.open_regular_file` does (not a FIFO, not
``/dev/zero``: a regular file of at most ``MAX_ARRAY_BYTES``), and what every member
declares is checked *before* anything is decompressed: in total at most
``MAX_ARRAY_BYTES`` once decompressed, and at most ``MAX_RATIO`` times the file's size
(beyond the first ``FREE_BYTES``), each ``.npy`` header's shape and dtype matching
its member's size exactly (``zipfile`` reads a member only up to the size it declares,
so the check bounds what is held), no object arrays. A ``.mat`` file's compressed
variables are inflated here, within the same limit, before scipy reads the file (scipy
decompresses a variable whole even to list it, so its sizes cannot be asked first).
Every problem is ``error(problem)``: one line, the caller names the file.
"""

from __future__ import annotations

import io
import math
import os
import struct
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

from synergies.textfile import open_regular_file

# A posture set of 3 million samples of 10 joints in float64, or a synergy database
# hundreds of times the size of the paper's: any real data file fits, a bomb does not.
MAX_ARRAY_BYTES = 256 * 1024**2
# Measured data compresses a few times at most (noise in the low bits); a bomb of zeros
# about a thousand times. Up to FREE_BYTES any ratio is accepted (small files).
MAX_RATIO = 50
FREE_BYTES = 16 * 1024**2
MAX_MEMBERS = 10_000  # a database has about a hundred arrays
_NPY_HEADERS = {
    (1, 0): np.lib.format.read_array_header_1_0,
    (2, 0): np.lib.format.read_array_header_2_0,
}


def _open(path: Path, error: Callable[[str], Exception], max_bytes: int) -> tuple[BinaryIO, int]:
    """The open file, and how many bytes its arrays may hold once decompressed."""

    def refused(message: str) -> Exception:
        # open_regular_file's messages start with the path; the caller adds it again
        return error(message.removeprefix(f"{path}: "))

    fd, info = open_regular_file(path, refused)
    if info.st_size > max_bytes:
        os.close(fd)
        raise error(f"{info.st_size} bytes, larger than {max_bytes}")
    return os.fdopen(fd, "rb"), min(max_bytes, max(FREE_BYTES, MAX_RATIO * info.st_size))


def _too_large(what: str, size: int | None, limit: int) -> str:
    """``size``: the bytes declared, None if only known to exceed ``limit``."""
    amount = f"more than {limit} bytes" if size is None else f"{size} bytes"
    excess = "" if size is None else f", more than {limit}"
    return (
        f"{what} of {amount} once decompressed{excess} (at most {MAX_RATIO} times the "
        f"file's size beyond {FREE_BYTES} bytes, {MAX_ARRAY_BYTES} in all)"
    )


def _member_header(archive: zipfile.ZipFile, member: zipfile.ZipInfo) -> str | None:
    """Why ``member`` cannot be read as the array its ``.npy`` header declares, or None."""
    with archive.open(member) as stream:
        version = np.lib.format.read_magic(stream)
        read_header = _NPY_HEADERS.get(version)
        if read_header is None:
            return f"NPY format version {version[0]}.{version[1]} is not supported"
        shape, _, dtype = read_header(stream)
        if dtype.hasobject:
            return "holds Python objects, not numbers"
        declared = math.prod(shape) * dtype.itemsize
        if stream.tell() + declared != member.file_size:
            return f"declares shape {shape} of {dtype}, but holds {member.file_size} bytes"
    return None


def read_npz(
    path: str | os.PathLike[str],
    error: Callable[[str], Exception],
    max_bytes: int = MAX_ARRAY_BYTES,
) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` at ``path`` by name (``.npy`` dropped, as ``np.load``
    names them); members that are not ``.npy`` are left out."""
    file = Path(path)
    stream, limit = _open(file, error, max_bytes)
    with stream:
        try:
            archive = zipfile.ZipFile(stream)
        except (zipfile.BadZipFile, OSError, ValueError, EOFError):
            raise error("not a readable NPZ file (not a zip archive)") from None
        with archive:
            members = [m for m in archive.infolist() if m.filename.endswith(".npy")]
            if len(members) > MAX_MEMBERS:
                raise error(f"{len(members)} arrays, more than {MAX_MEMBERS}")
            declared = sum(m.file_size for m in members)
            if declared > limit:
                raise error(_too_large("arrays", declared, limit))
            arrays = {}
            for member in members:
                name = member.filename.removesuffix(".npy")
                try:
                    problem = _member_header(archive, member)
                    if problem is None:
                        with archive.open(member) as data:
                            arrays[name] = np.lib.format.read_array(data, allow_pickle=False)
                # zipfile, zlib and numpy's header parser raise many types on damage
                except Exception as err:
                    problem = f"not readable ({err.__class__.__name__})"
                if problem is not None:
                    raise error(f"array {name!r}: {problem}")
    return arrays


_MAT5_HEADER = 128
_MI_MATRIX, _MI_COMPRESSED = 14, 15


def _inflate_mat5(data: bytes, limit: int) -> bytes | None:
    """A MAT v5 file's bytes with every compressed variable inflated in place, at most
    ``limit`` bytes decompressed in all (None past it): scipy, given the compressed
    file, decompresses a variable whole even to list it. Other bytes are kept as they
    are (scipy checks them); a file that is not v5 is returned as it is."""
    if len(data) < _MAT5_HEADER or data[124:126] not in (b"\x00\x01", b"\x01\x00"):
        return data  # MAT v4 (uncompressed: bounded by the file) or v7.3 (refused by scipy)
    order = "<" if data[126:128] == b"IM" else ">"
    out, position, inflated = [data[:_MAT5_HEADER]], _MAT5_HEADER, 0
    while position + 8 <= len(data):
        mdtype, size = struct.unpack(f"{order}II", data[position : position + 8])
        end = position + 8 + size
        if mdtype != _MI_COMPRESSED:
            out.append(data[position:end])
        else:
            inflator = zlib.decompressobj()
            # one byte past what is left: more than that is a bomb, refused unread
            element = inflator.decompress(data[position + 8 : end], limit - inflated + 1)
            inflated += len(element)
            if inflated > limit:
                return None
            out.append(element)  # a whole miMATRIX element, its tag included
        position = end
    out.append(data[position:])
    return b"".join(out)


def read_mat(
    path: str | os.PathLike[str],
    error: Callable[[str], Exception],
    max_bytes: int = MAX_ARRAY_BYTES,
) -> dict[str, object]:
    """The variables of the MATLAB file at ``path`` (``__header__`` and such left out)."""
    import scipy.io  # only needed for .mat files

    stream, limit = _open(Path(path), error, max_bytes)
    with stream:
        data = stream.read(max_bytes + 1)
    try:
        inflated = _inflate_mat5(data, limit)
    except zlib.error:
        raise error("not a readable MATLAB file (a damaged compressed variable)") from None
    if inflated is None:
        raise error(_too_large("variables", None, limit))
    try:
        content = scipy.io.loadmat(io.BytesIO(inflated))
    except Exception as err:  # scipy raises several types for foreign files
        raise error(f"not a readable MATLAB file ({err.__class__.__name__})") from None
    return {k: v for k, v in content.items() if not k.startswith("__")}
