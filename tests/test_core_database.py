"""The synergy database: build, lookup, on-demand FDMS, and bit-exact save/load."""

from __future__ import annotations

import errno
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from synergies.database import SynergyDatabase
from synergies.datasets import grasp_set
from synergies.errors import (
    DatabaseError,
    FdmsRuntimeError,
    InvalidUnitError,
    UnknownSynergyError,
)
from synergies.hand import HAND
from synergies.synergy import Synergy, data_hash, fit_fdms, fit_grasp_synergy, fit_task_synergy
from synergies.units import STANDARD_UNITS

PROPERTY = settings(max_examples=30, deadline=None)
MID = (HAND.lower + HAND.upper) / 2
ARRAYS = ("mean", "eigenvalues", "components")


def hand_data(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scales = 0.3 * 0.7 ** np.arange(10) * rng.uniform(0.8, 1.2, 10)
    rotation, _ = np.linalg.qr(rng.standard_normal((10, 10)))
    return MID + (rng.standard_normal((n, 10)) * scales) @ rotation.T


@pytest.fixture(scope="module")
def db() -> SynergyDatabase:
    return SynergyDatabase.build(grasp_set())


def assert_same_synergy(a: Synergy, b: Synergy, atol: float = 0.0) -> None:
    """Bit-exact, or within ``atol`` for arrays computed on another machine (another
    CPU's NumPy and OpenBLAS kernels round differently in the last bits)."""
    assert (a.name, a.kind, a.unit, a.mode, a.source_hash) == (
        b.name, b.kind, b.unit, b.mode, b.source_hash,
    )  # fmt: skip
    assert a.pca.n_samples == b.pca.n_samples
    for name in ARRAYS:
        x, y = getattr(a.pca, name), getattr(b.pca, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        if atol:
            np.testing.assert_allclose(x, y, rtol=0, atol=atol, err_msg=name)
            continue
        assert np.array_equal(x, y), name
        assert x.tobytes() == y.tobytes(), name  # bit-exact, signed zeros included


def assert_same_database(a: SynergyDatabase, b: SynergyDatabase, seed: int = 0) -> None:
    assert a.names == b.names
    assert a.mode == b.mode
    assert a.grasp_postures.tobytes() == b.grasp_postures.tobytes()
    assert a.grasp_postures.shape == b.grasp_postures.shape
    rng = np.random.default_rng(seed)
    postures = rng.uniform(HAND.lower - 0.2, HAND.upper + 0.2, (50, 10))
    lock = rng.uniform(HAND.lower, HAND.upper)
    for name in a.names:
        sa, sb = a.get(name), b.get(name)
        assert_same_synergy(sa, sb)
        for k in sorted({0, 1, sa.max_pcs // 2, sa.max_pcs}):
            assert np.array_equal(sa.project(postures, k, lock), sb.project(postures, k, lock))
            assert np.array_equal(
                sa.project(postures[0], k, lock), sb.project(postures[0], k, lock)
            )
            assert np.array_equal(sa.coords(postures, k), sb.coords(postures, k))


# -- build and lookup -------------------------------------------------------------------------


def test_build_has_grasp_and_the_twelve_fdms_in_order(db: SynergyDatabase) -> None:
    assert db.names == ("grasp", *(f"fdms:{u.code}" for u in STANDARD_UNITS))
    assert db.mode == "centred"
    grasp = db.get("grasp")
    assert grasp.kind == "grasp" and grasp.max_pcs == 10
    assert grasp.source_hash == data_hash(grasp_set())
    for unit in STANDARD_UNITS:
        syn = db.get(f"fdms:{unit.code}")
        assert syn.kind == "fdms" and syn.unit == unit and syn.max_pcs == unit.n_joints
        assert_same_synergy(syn, fit_fdms(grasp_set(), unit))
    # FDMS MMMMM equals the grasp synergy, array by array
    for name in ARRAYS:
        assert np.array_equal(getattr(db.get("fdms:MMMMM").pca, name), getattr(grasp.pca, name))


def test_unknown_synergy_lists_the_valid_names(db: SynergyDatabase) -> None:
    with pytest.raises(UnknownSynergyError) as info:
        db.get("task:nope")
    message = str(info.value)
    assert message.startswith("unknown synergy 'task:nope'; valid: grasp, fdms:MMMMM, fdms:MFFFF")
    assert "\n" not in message
    assert info.value.valid == db.names
    with pytest.raises(UnknownSynergyError, match="unknown synergy 'Grasp'; valid: grasp"):
        db.get("Grasp")


def test_invalid_fdms_name_names_the_bad_character(db: SynergyDatabase) -> None:
    with pytest.raises(InvalidUnitError, match="'Q' at position 4"):
        db.get("fdms:MMFQF")


def test_any_unit_is_fitted_on_demand_and_cached() -> None:
    db = SynergyDatabase.build(grasp_set())
    assert "fdms:FMFMF" not in db.names
    syn = db.get("fdms:FMFMF")
    assert "fdms:FMFMF" in db.names
    assert db.fdms("fmfmf") is syn and db.get("fdms:FMFMF") is syn
    assert_same_synergy(syn, fit_fdms(grasp_set(), "FMFMF"))
    hold = db.fdms("FFFFF")
    assert hold.max_pcs == 0


def test_build_with_demos_and_paper_mode() -> None:
    demos = {"scissors": [hand_data(1, 40), hand_data(2, 30)], "switch": [hand_data(3, 50)]}
    db = SynergyDatabase.build(grasp_set(), demos, mode="paper")
    assert db.names[-2:] == ("task:scissors", "task:switch")
    assert all(db.get(n).mode == "paper" for n in db.names)
    assert_same_synergy(
        db.get("task:scissors"), fit_task_synergy("scissors", demos["scissors"], "paper")
    )
    assert db.fdms("FMFMF").mode == "paper"
    with pytest.raises(Exception, match="unknown PCA mode 'mean'"):
        SynergyDatabase.build(grasp_set(), mode="mean")


def test_build_copies_the_grasp_postures() -> None:
    data = hand_data(4, 30)
    db = SynergyDatabase.build(data)
    data[0, 0] = 99.0
    assert db.grasp_postures[0, 0] != 99.0
    assert_same_synergy(db.get("grasp"), fit_grasp_synergy(db.grasp_postures))


# -- save / load -------------------------------------------------------------------------------


def test_default_grasp_database_round_trips_bit_exactly(
    db: SynergyDatabase, tmp_path: Path
) -> None:
    db.fdms("FMFMF")  # an on-demand FDMS is saved too
    written = db.save(tmp_path / "db.yaml")
    assert written == tmp_path / "db.yaml"
    assert (tmp_path / "db.npz").is_file()
    document = yaml.safe_load(written.read_text())
    assert document["format"] == "fdms-synergy-database" and document["version"] == 2
    assert document["grasp_postures_hash"] == data_hash(db.grasp_postures)
    assert [entry["name"] for entry in document["synergies"]] == list(db.names)
    loaded = SynergyDatabase.load(written)
    assert_same_database(db, loaded)
    # A unit the file does not hold is rebuilt from the loaded grasp set, bit-identically.
    assert_same_synergy(loaded.fdms("MFMFM"), fit_fdms(db.grasp_postures, "MFMFM"))


@PROPERTY
@given(st.integers(0, 2**32 - 1), st.sampled_from(("centred", "paper")), st.booleans())
def test_save_load_is_bit_exact_on_random_data(seed: int, mode: str, with_task: bool) -> None:
    rng = np.random.default_rng(seed)
    grasp = hand_data(seed, int(rng.integers(12, 80)))
    # include awkward values: negative zero, subnormals, values with long mantissas
    grasp[0, 0] = -0.0
    grasp[1, 1] = 5e-324
    grasp[2, 2] = 1 / 3
    demos = {"toy": [hand_data(seed + 1, 25)]} if with_task else None
    db = SynergyDatabase.build(grasp, demos, mode=mode)
    with tempfile.TemporaryDirectory() as folder:
        loaded = SynergyDatabase.load(db.save(Path(folder) / "sub" / "db"))
        assert_same_database(db, loaded, seed)
        # save(load(save(db))) gives the same files
        first = (Path(folder) / "sub" / "db.npz").read_bytes()
        second_yaml = loaded.save(Path(folder) / "again.yaml")
        assert second_yaml.read_text() == (Path(folder) / "sub" / "db.yaml").read_text().replace(
            "db.npz", "again.npz"
        )
        assert len((Path(folder) / "again.npz").read_bytes()) == len(first)


def test_load_reports_missing_and_foreign_files(db: SynergyDatabase, tmp_path: Path) -> None:
    with pytest.raises(DatabaseError, match="no such synergy database file"):
        SynergyDatabase.load(tmp_path / "missing.yaml")
    (tmp_path / "other.yaml").write_text("just: a mapping\n")
    with pytest.raises(DatabaseError, match="not a synergy database"):
        SynergyDatabase.load(tmp_path / "other.yaml")
    (tmp_path / "broken.yaml").write_text("a: [unclosed\n")
    with pytest.raises(DatabaseError, match="not valid YAML"):
        SynergyDatabase.load(tmp_path / "broken.yaml")

    path = db.save(tmp_path / "db.yaml")
    document = yaml.safe_load(path.read_text())

    def write(changed: dict) -> Path:
        target = tmp_path / "changed.yaml"
        target.write_text(yaml.safe_dump(changed, sort_keys=False))
        return target

    with pytest.raises(DatabaseError, match="unsupported version 3"):
        SynergyDatabase.load(write({**document, "version": 3}))
    with pytest.raises(DatabaseError, match="cannot read the database arrays"):
        SynergyDatabase.load(write({**document, "arrays": "nothing.npz"}))
    with pytest.raises(DatabaseError, match="missing or malformed field"):
        SynergyDatabase.load(write({k: v for k, v in document.items() if k != "synergies"}))
    with pytest.raises(DatabaseError, match="unknown PCA mode 'mean'"):
        SynergyDatabase.load(write({**document, "mode": "mean"}))
    entries = [dict(e) for e in document["synergies"]]
    entries[1]["unit"] = "MFFFX"
    with pytest.raises(DatabaseError, match="'X' at position 5"):
        SynergyDatabase.load(write({**document, "synergies": entries}))
    entries = [dict(e) for e in document["synergies"]]
    assert entries[2]["name"] == "fdms:MFFFF"
    entries[2]["unit"] = "MMFFF"  # arrays of MFFFF (2 dims) under a 4-joint unit
    del entries[2]["joints"]  # (with them, the joint names would not match first)
    with pytest.raises(DatabaseError, match=r"fdms:MFFFF.: mean has shape \(2,\), expected \(4,\)"):
        SynergyDatabase.load(write({**document, "synergies": entries}))
    (tmp_path / "garbage.npz").write_bytes(b"not a zip file")
    with pytest.raises(DatabaseError, match="cannot read the database arrays"):
        SynergyDatabase.load(write({**document, "arrays": "garbage.npz"}))


def test_save_with_a_directory_in_the_way_of_the_yaml_writes_nothing(
    db: SynergyDatabase, tmp_path: Path
) -> None:
    """Both files are checked first: the .npz beside it is not replaced (it was, before
    the rename of the .yaml failed)."""
    (tmp_path / "db.npz").write_text("OLD\n")
    (tmp_path / "db.yaml").mkdir()
    with pytest.raises(DatabaseError, match=r"^cannot write .*db\.yaml: ") as info:
        db.save(tmp_path / "db.yaml")
    assert (tmp_path / "db.npz").read_bytes() == b"OLD\n"
    assert str(info.value).endswith(": it is a directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["db.npz", "db.yaml"]


def test_save_on_a_full_disk_is_a_runtime_failure_and_keeps_the_old_files(
    db: SynergyDatabase, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The world failing (ENOSPC while the arrays are written) is exit 1, not bad input;
    the database that was there stays."""
    (tmp_path / "db.npz").write_text("OLD\n")
    (tmp_path / "db.yaml").write_text("OLD\n")

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez", full)
    with pytest.raises(FdmsRuntimeError, match=r"^cannot write .*db\.npz: No space left"):
        db.save(tmp_path / "db.yaml")
    assert sorted(p.read_text() for p in tmp_path.iterdir()) == ["OLD\n", "OLD\n"]


def test_save_as_yml_writes_that_file_and_it_loads(db: SynergyDatabase, tmp_path: Path) -> None:
    """X.yml is the file the user named (before, X.yaml was written, over whatever
    was there); its arrays are X.npz."""
    (tmp_path / "db.yaml").write_text("precious: true\n")
    assert db.save(tmp_path / "db.yml") == tmp_path / "db.yml"
    assert (tmp_path / "db.yaml").read_text() == "precious: true\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["db.npz", "db.yaml", "db.yml"]
    assert SynergyDatabase.load(tmp_path / "db.yml").names == db.names


def test_load_rejects_arrays_that_do_not_match_their_hash(tmp_path: Path) -> None:
    from synergies.datasets import grasp_set

    database = SynergyDatabase.build(grasp_set()[::4])
    saved = database.save(tmp_path / "db.yaml")
    npz = saved.with_suffix(".npz")
    with np.load(npz) as archive:
        arrays = {key: archive[key] for key in archive.files}
    arrays["grasp_postures"] = arrays["grasp_postures"] + 1e-9
    np.savez(npz, **arrays)
    with pytest.raises(DatabaseError, match="sha256"):
        SynergyDatabase.load(saved)


# -- the file without our code, and the layout before version 2 ---------------------------

V1_FILE = Path(__file__).parent / "data" / "synergy-db-v1" / "db.yaml"


def test_the_file_explains_itself_to_plain_numpy_and_yaml(
    db: SynergyDatabase, tmp_path: Path
) -> None:
    """A reader with numpy and yaml only: arrays by synergy name, the joint names of
    each synergy, and the eigenvector layout (columns) written in the file."""
    path = db.save(tmp_path / "db.yaml")
    document = yaml.safe_load(path.read_text())
    assert "COLUMN i" in document["layout"]["components"]
    assert document["grasp_postures_joints"] == list(HAND.joints)
    entry = next(e for e in document["synergies"] if e["name"] == "fdms:MMFFF")
    assert entry["joints"] == ["thumb_rot", "thumb_mcp", "index_mcp", "index_pip"]
    with np.load(path.with_suffix(".npz")) as npz:
        assert "fdms:MMFFF/components" in npz.files and not any(
            key.startswith("s0_") for key in npz.files
        )
        components = npz[entry["arrays"]["components"]]
        mean = npz[entry["arrays"]["mean"]]
    # Project a posture with the file alone, as the layout says, and compare with ours.
    synergy = db.get("fdms:MMFFF")
    posture = db.grasp_postures[7]
    S = components[:, :2]
    sub = posture[[HAND.joints.index(j) for j in entry["joints"]]]
    by_hand = mean + S @ (S.T @ (sub - mean))
    ours = synergy.project(posture, 2, lock_values=posture, clamp=False)
    np.testing.assert_allclose(ours[list(synergy.joint_indices)], by_hand, atol=1e-12)


def test_a_version_1_file_arrays_by_position_still_loads() -> None:
    """tests/data/synergy-db-v1 was written by the version-1 code (arrays s0_mean ...),
    on another machine: rebuilt here, its fits agree to the last bits' rounding."""
    assert yaml.safe_load(V1_FILE.read_text())["version"] == 1
    with np.load(V1_FILE.with_suffix(".npz")) as npz:
        assert "s0_components" in npz.files
    loaded = SynergyDatabase.load(V1_FILE)
    assert loaded.names[0] == "grasp" and "task:switch" in loaded.names
    rebuilt = SynergyDatabase.build(loaded.grasp_postures)
    for name in rebuilt.names:
        assert_same_synergy(loaded.get(name), rebuilt.get(name), atol=1e-12)


def test_joint_names_that_do_not_match_the_unit_are_refused(
    db: SynergyDatabase, tmp_path: Path
) -> None:
    path = db.save(tmp_path / "db.yaml")
    document = yaml.safe_load(path.read_text())
    document["synergies"][2]["joints"] = ["index_mcp", "index_pip"]
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    with pytest.raises(DatabaseError, match="lists joints index_mcp, index_pip"):
        SynergyDatabase.load(path)
