"""What travels with every recording besides the messages: metadata and attachments.

Written at the start of the file, before any message, so even a recording killed
after a second carries them: the software version, scene, source and synergy as
MCAP metadata (``fdms.session``); the calibration and retargeting map (YAML) and
the synergy database used (a SHA-256 and a fingerprint always, see
``app.mcapfile.database_fingerprint``; its YAML + NPZ files as attachments when it came
from a file, since the embedded default can be rebuilt).
``recorded_database`` gets that database back for a replay with the recorded synergy.
"""

from __future__ import annotations

import hashlib
import platform
import tempfile
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from app.mcapfile.database_fingerprint import database_fingerprint, fingerprints_match
from app.mcapfile.errors import CorruptRecordingError
from synergies.errors import FdmsError
from synergies.textfile import load_yaml

if TYPE_CHECKING:
    from app.mcapfile.writer import RecordingWriter
    from synergies.database import SynergyDatabase
    from synergies.hand import HandDescription

SESSION_METADATA = "fdms.session"
DATABASE_METADATA = "fdms.synergy_database"
CALIBRATION_ATTACHMENT = "calibration.yaml"
RETARGET_ATTACHMENT = "retarget.yaml"
DATABASE_YAML_ATTACHMENT = "synergy_database.yaml"
DATABASE_NPZ_ATTACHMENT = "synergy_database.npz"
EMBEDDED_DATABASE = "embedded default"


@dataclass(frozen=True)
class SessionInfo:
    """Describes a session; every field is optional."""

    name: str = "session"
    source: str = ""  # source spec, e.g. "synthetic:switch"
    scene: str = ""
    synergy: str = ""  # active synergy at start, e.g. "fdms:MMFFF"
    pcs: int | None = None
    calibration_yaml: str | None = None
    retarget_yaml: str | None = None
    database: SynergyDatabase | None = None  # saved into the file as attachments
    database_path: str | None = None  # where it came from (None: the embedded default)
    extra: dict[str, str] = field(default_factory=dict)


def software_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for package in ("fdms-teleop", "mcap", "numpy", "mujoco"):
        try:
            versions[package] = importlib_metadata.version(package)
        except importlib_metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions


def _database_files(path: str) -> tuple[bytes, bytes]:
    """The YAML and NPZ of a database file as saved by ``SynergyDatabase.save``."""
    yaml_path = Path(path)
    yaml_bytes = yaml_path.read_bytes()
    # The database this session loaded (so read before): its arrays file, by name.
    document = attachment_document(DATABASE_YAML_ATTACHMENT, yaml_bytes, yaml_path)
    arrays = document.get("arrays", "") if isinstance(document, dict) else ""
    return yaml_bytes, (yaml_path.parent / str(arrays)).read_bytes()


def database_digest(database: SynergyDatabase) -> str:
    """SHA-256 over what defines the database: each synergy's identity and PCA arrays.

    Computed from memory, not from saved files (NPZ zip entries carry write times, and
    a full disk must not stop a recording from starting).
    """
    digest = hashlib.sha256(str(database.mode).encode())
    digest.update(np.ascontiguousarray(database.grasp_postures, dtype=float).tobytes())
    for syn in database.synergies.values():
        identity = f"{syn.name}|{syn.kind}|{syn.unit.code}|{syn.pca.mode}|{syn.pca.n_samples}"
        digest.update(identity.encode())
        for array in (syn.pca.mean, syn.pca.eigenvalues, syn.pca.components):
            digest.update(np.ascontiguousarray(array, dtype=float).tobytes())
    return digest.hexdigest()


def write_session_header(writer: RecordingWriter, session: SessionInfo, started_ns: int) -> None:
    meta: dict[str, Any] = {
        "name": session.name,
        "source": session.source,
        "scene": session.scene,
        "synergy": session.synergy,
        "pcs": "" if session.pcs is None else str(session.pcs),
        "started_at_ns": str(started_ns),
        "host": platform.node(),
        **{f"version.{k}": v for k, v in software_versions().items()},
        **session.extra,
    }
    writer.add_metadata(SESSION_METADATA, meta)
    if session.calibration_yaml is not None:
        writer.add_attachment(
            CALIBRATION_ATTACHMENT,
            "application/yaml",
            session.calibration_yaml.encode(),
            started_ns,
        )
    if session.retarget_yaml is not None:
        writer.add_attachment(
            RETARGET_ATTACHMENT, "application/yaml", session.retarget_yaml.encode(), started_ns
        )
    if session.database is not None:
        writer.add_metadata(
            DATABASE_METADATA,
            {
                "sha256": database_digest(session.database),
                "fingerprint": database_fingerprint(session.database),
                "file": session.database_path or EMBEDDED_DATABASE,
                "mode": session.database.mode,
                "synergies": ",".join(session.database.names),
                # Another hand than the paper's is named (the paper's files stay as
                # they were): its database is over that hand's joints.
                **({} if session.database.hand.is_paper else {"hand": session.database.hand.name}),
            },
        )
        # The embedded default is rebuilt on replay and checked against the hash; a
        # database from a file travels with the recording (a few hundred kB).
        if session.database_path is not None:
            yaml_bytes, npz_bytes = _database_files(session.database_path)
            writer.add_attachment(
                DATABASE_YAML_ATTACHMENT, "application/yaml", yaml_bytes, started_ns
            )
            writer.add_attachment(
                DATABASE_NPZ_ATTACHMENT, "application/octet-stream", npz_bytes, started_ns
            )


def attachment_document(name: str, data: bytes, path: object = None) -> object:
    """A recorded YAML attachment, parsed; one line naming it (and the recording at
    ``path``) when it is not YAML. The file is untrusted: beside syntax errors, PyYAML
    raises ValueError for an impossible date and RecursionError for deep nesting."""
    where = "" if path is None else f"{path}: "
    try:
        text = data.decode("utf-8")  # fdms writes its attachments in UTF-8
    except UnicodeDecodeError:
        raise CorruptRecordingError(
            f"{where}recorded attachment {name} is not valid YAML (not UTF-8 text)"
        ) from None
    # The project's one YAML reader: its problem is "not valid YAML (...)".
    return load_yaml(text, lambda problem: CorruptRecordingError(
        f"{where}recorded attachment {name} is {problem}"
    ))  # fmt: skip


def _arrays_name(yaml_bytes: bytes) -> str:
    """The arrays file a recorded database YAML names: a bare ``.npz`` file name (the
    attachment is untrusted: no path may lead out of the folder it is read in)."""
    document = attachment_document(DATABASE_YAML_ATTACHMENT, yaml_bytes)
    arrays = document.get("arrays") if isinstance(document, dict) else None
    if not isinstance(arrays, str) or Path(arrays).name != arrays or not arrays.endswith(".npz"):
        raise CorruptRecordingError(
            f"the recorded synergy database names no arrays file ({DATABASE_YAML_ATTACHMENT})"
        )
    return arrays


def recorded_database(
    attachments: dict[str, bytes],
    metadata: dict[str, dict[str, str]],
    hand: HandDescription | None = None,
) -> SynergyDatabase:
    """The synergy database a recording was made with, over ``hand``'s joints.

    From its attachments when it travelled with the file; the embedded default is
    rebuilt and must match the recorded hash, or the recorded fingerprint on a machine
    that rounds differently (else the software's data changed).
    ``hand`` must be the hand the recording names (None: the recorded hand must be
    the paper's, which files written before hands had a name always are).
    """
    from synergies.database import SynergyDatabase
    from synergies.hand import HAND

    info = metadata.get(DATABASE_METADATA)
    recorded = (info or {}).get("hand", HAND.name)
    if hand is None and recorded != HAND.name:
        raise FdmsError(f"the recording was made with hand {recorded!r}: give that hand")
    hand = HAND if hand is None else hand
    if hand.name != recorded:
        raise FdmsError(f"the recording was made with hand {recorded!r}, not hand {hand.name!r}")
    if DATABASE_YAML_ATTACHMENT in attachments and DATABASE_NPZ_ATTACHMENT in attachments:
        with tempfile.TemporaryDirectory(prefix="fdms-db-") as tmp:
            yaml_path = Path(tmp) / DATABASE_YAML_ATTACHMENT
            yaml_path.write_bytes(attachments[DATABASE_YAML_ATTACHMENT])
            # The arrays go where the YAML says: the file the session's database named
            # next to itself (its own stem, not the attachment's).
            arrays = _arrays_name(attachments[DATABASE_YAML_ATTACHMENT])
            (Path(tmp) / arrays).write_bytes(attachments[DATABASE_NPZ_ATTACHMENT])
            return SynergyDatabase.load(yaml_path, hand=hand)
    if info is None:
        raise CorruptRecordingError("recording names no synergy database (fdms.synergy_database)")
    if info.get("file") != EMBEDDED_DATABASE:
        raise CorruptRecordingError(
            f"recording used the synergy database {info.get('file')} but does not carry it"
        )
    database = SynergyDatabase.build_default(info.get("mode", "centred"), hand=hand)
    for name in filter(None, info.get("synergies", "").split(",")):
        database.get(name)  # FDMS units the session had fitted beyond the default 12
    if database_digest(database) == info.get("sha256"):
        return database
    # Another CPU rounds the same fit differently (database_fingerprint says why).
    if fingerprints_match(info.get("fingerprint", ""), database_fingerprint(database)):
        return database
    why = "" if "fingerprint" in info else "; an older file, no fingerprint to tell rounding apart"
    raise CorruptRecordingError(
        "the embedded synergy database differs from the one this session was recorded "
        f"with (sha256 mismatch{why}); pass the database explicitly"
    )
