"""A recording made with the embedded database replays on a machine that rounds the
same fit differently (app/mcapfile/database_fingerprint.py), and only there: a change
of the data beyond rounding is still refused, a garbled fingerprint matches nothing."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.mcapfile.database_fingerprint import RTOL, database_fingerprint, fingerprints_match
from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.metadata import (
    DATABASE_METADATA,
    EMBEDDED_DATABASE,
    database_digest,
    recorded_database,
)
from synergies.database import SynergyDatabase


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


@pytest.fixture(scope="module")
def fingerprint(database: SynergyDatabase) -> str:
    return database_fingerprint(database)


def scaled(fingerprint: str, synergy: int, field: int, factor: float) -> str:
    """The fingerprint with one synergy's mean (5) or eigenvalues (6) scaled."""
    document = json.loads(fingerprint)
    values = document["synergies"][synergy][field]
    document["synergies"][synergy][field] = [v * factor for v in values]
    return json.dumps(document)


def test_a_fingerprint_matches_itself_and_the_same_fit_rounded_otherwise(fingerprint: str) -> None:
    assert fingerprints_match(fingerprint, fingerprint)
    # Rounding on another CPU: ~1e-15 relative.
    for synergy, field in ((0, 6), (13, 5), (16, 6)):
        assert fingerprints_match(scaled(fingerprint, synergy, field, 1 + 4e-15), fingerprint)


@pytest.mark.parametrize("factor", [1 + 100 * RTOL, 1 - 1e-6, 1.01])
def test_a_change_beyond_rounding_does_not_match(fingerprint: str, factor: float) -> None:
    for synergy, field in ((0, 6), (13, 5), (16, 6)):
        assert not fingerprints_match(scaled(fingerprint, synergy, field, factor), fingerprint)


def test_another_identity_or_layout_does_not_match(fingerprint: str) -> None:
    document = json.loads(fingerprint)
    renamed = json.loads(fingerprint)
    renamed["synergies"][1][0] = "fdms:FFFFF"
    fewer = json.loads(fingerprint)
    fewer["synergies"].pop()
    other_count = json.loads(fingerprint)
    other_count["synergies"][2][4] += 1
    newer = {**document, "version": document["version"] + 1}
    for changed in (renamed, fewer, other_count, newer):
        assert not fingerprints_match(json.dumps(changed), fingerprint)


@pytest.mark.parametrize(
    "garbled",
    ["", "not json", "[]", "null", '{"version": 1}', "[" * 100_000, '{"version": 1, "mode": NaN}'],
)
def test_a_garbled_fingerprint_matches_nothing(fingerprint: str, garbled: str) -> None:
    assert not fingerprints_match(garbled, fingerprint)


def test_non_finite_numbers_never_match(fingerprint: str) -> None:
    nan = scaled(fingerprint, 0, 6, float("nan"))
    assert not fingerprints_match(nan, nan)


def metadata(database: SynergyDatabase, **info: str) -> dict[str, dict[str, str]]:
    base = {
        "file": EMBEDDED_DATABASE,
        "mode": database.mode,
        "synergies": ",".join(database.names),
        "sha256": database_digest(database),
        "fingerprint": database_fingerprint(database),
    }
    return {DATABASE_METADATA: {**base, **info}}


def test_a_recording_from_a_machine_that_rounds_otherwise_replays(
    database: SynergyDatabase, fingerprint: str
) -> None:
    """Its hash names the other machine's bits; its fingerprint is that fit, rounded."""
    other = metadata(database, sha256="0" * 64, fingerprint=scaled(fingerprint, 13, 6, 1 + 4e-15))
    rebuilt = recorded_database({}, other)
    assert database_digest(rebuilt) == database_digest(database)


def test_a_recording_of_other_data_is_refused_with_its_cause(
    database: SynergyDatabase, fingerprint: str
) -> None:
    changed = metadata(database, sha256="0" * 64, fingerprint=scaled(fingerprint, 13, 6, 1.001))
    with pytest.raises(CorruptRecordingError, match=r"\(sha256 mismatch\); pass the database"):
        recorded_database({}, changed)
    older = metadata(database, sha256="0" * 64)
    del older[DATABASE_METADATA]["fingerprint"]
    with pytest.raises(CorruptRecordingError, match="an older file, no fingerprint"):
        recorded_database({}, older)
    # The hash still decides alone where it matches.
    same = metadata(database, fingerprint="garbled")
    assert np.array_equal(recorded_database({}, same).grasp_postures, database.grasp_postures)
