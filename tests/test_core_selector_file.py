"""The automatic selector stored in a synergy database file (``fdms fit -o``) is checked
whole when the file is read (SelectorModel.from_document): a field missing or of the
wrong type, an emission array of the wrong shape or dtype, NaN, a std the emission
cannot divide by, a number out of the filter's range, a unit that is no code of the
hand or has no M finger -- each is one line naming the file and the field (exit 2 from
``fdms project --db FILE --synergy auto``), never a model that fails or goes quiet
while streaming. Real files: what ``fdms fit`` writes, its selector section edited."""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml
from fdms_cli import run_fdms

from synergies.auto import approximate_with_selector
from synergies.database import SynergyDatabase
from synergies.errors import DatabaseError
from synergies.selection import SelectorModel
from synergies.selection_fit import default_selector, embedded_demos
from synergies.switching import SynergySwitcher

WAIT = 300.0  # only guards against a hang
Saved = tuple[dict, dict[str, np.ndarray]]
Edit = Callable[[dict, dict[str, np.ndarray]], object]


@pytest.fixture(scope="module")
def fitted(tmp_path_factory: pytest.TempPathFactory) -> Saved:
    """``fdms fit -o db.yaml`` on the embedded data: (its YAML document, its arrays)."""
    path = tmp_path_factory.mktemp("fit") / "db.yaml"
    result = run_fdms("fit", "-o", str(path), timeout=WAIT)
    assert result.returncode == 0, result.stderr
    with np.load(path.with_suffix(".npz")) as npz:
        arrays = {key: npz[key] for key in npz.files}
    document = yaml.safe_load(path.read_text())
    assert document["selector"]["arrays"] == "selector" and "selector_std" in arrays
    return document, arrays


def write(saved: Saved, folder: Path, edit: Edit | None = None) -> Path:
    """The fitted database in ``folder``, its selector section (or arrays) edited."""
    document, arrays = copy.deepcopy(saved[0]), dict(saved[1])
    if edit is not None:
        edit(document, arrays)
    np.savez(folder / "db.npz", **arrays)  # type: ignore[arg-type]
    path = folder / "db.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def put(name: str, value: object) -> Edit:
    return lambda document, arrays: document["selector"].__setitem__(name, value)


def drop(name: str) -> Edit:
    return lambda document, arrays: document["selector"].pop(name)


def unit(index: int, value: object) -> Edit:
    return lambda document, arrays: document["selector"]["units"].__setitem__(index, value)


def section(make: Callable[[dict], object]) -> Edit:
    return lambda document, arrays: document.__setitem__("selector", make(document["selector"]))


def array(key: str, make: Callable[[np.ndarray], np.ndarray]) -> Edit:
    return lambda document, arrays: arrays.__setitem__(key, make(arrays[key]))


def fill(value: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda a: np.full(a.shape, value)


# name: (edit of the selector section or its arrays, what the one line must say)
BAD_FIELDS: dict[str, tuple[Edit, str]] = {
    "section a list": (section(list), r"selector: must be a mapping of fields, got \["),
    "section of nothing": (section(lambda s: {"0": 1}), "selector: field 'units' is missing"),
    "field missing": (drop("temperature"), "selector: field 'temperature' is missing"),
    "units a string": (put("units", "MMMMM"), "selector: units must be a non-empty list"),
    "units empty": (put("units", []), "selector: units must be a non-empty list"),
    "unit a number": (unit(3, 12345), r"selector: units\[3\] must be a unit code like 'MMFFF'"),
    "unit not M/F": (unit(3, "MMXFF"), r"selector: units\[3\]: function unit 'MMXFF'"),
    "unit of 4 fingers": (unit(3, "MMFF"), r"selector: units\[3\]: .* needs 5"),
    "unit all fixed": (unit(1, "FFFFF"), r"selector: units\[1\] 'FFFFF' fixes every finger"),
    "units repeated": (unit(3, "mmmmm"), "selector: units must be distinct"),
    "fitted a string": (put("fitted", "yes"), "selector: fitted must be a list of true/false"),
    "fitted strings": (put("fitted", ["false"] * 12), "selector: fitted must be 12 true/false"),
    "fitted short": (put("fitted", [True] * 11), "selector: fitted must be 12 true/false"),
    "number a string": (put("stay", "0.98"), r"selector: stay must be a number in \(0, 1\)"),
    "number a huge int": (put("temperature", 10**400), "selector: temperature must be a number"),
    "number a bool": (put("dwell_s", True), "selector: dwell_s must be a number >= 0"),
    "number NaN": (put("switch_p", float("nan")), "selector: switch_p must be a number"),
    "number inf": (put("activity_rad", float("inf")), "selector: activity_rad must be a number"),
    "number null": (put("unfitted_penalty", None), "selector: unfitted_penalty must be a number"),
    "stay 1": (put("stay", 1), r"selector: stay must be a number in \(0, 1\), got 1"),
    "switch_p 0": (put("switch_p", 0.0), r"selector: switch_p must be a number in \(0, 1\]"),
    "dwell_s negative": (put("dwell_s", -0.1), "selector: dwell_s must be a number >= 0"),
    "temperature 0": (put("temperature", 0.0), r"selector: temperature must be a number in \(0,"),
    "temperature huge": (put("temperature", 1e300), r"selector: temperature .* got 1e\+300"),
    "penalty negative": (put("unfitted_penalty", -1.0), r"selector: unfitted_penalty .* \[0,"),
    "window of an hour": (put("window_s", 3600.0), r"selector: window_s must be a number in \(0,"),
    "activity 0": (put("activity_rad", 0.0), "selector: activity_rad must be a number > 0"),
    "initial elsewhere": (put("initial", "MFMFF"), "selector: initial unit 'MFMFF' is not one"),
    "initial a list": (put("initial", ["MMMMM"]), r"selector: initial unit \['MMMMM'\] is not"),
    "arrays not a key": (put("arrays", ["selector"]), "selector: arrays must be a key prefix"),
    "array missing": (
        lambda document, arrays: arrays.pop("selector_mean"),
        "selector: array 'selector_mean' is missing from the database arrays",
    ),
    "mean 1-D": (
        array("selector_mean", lambda a: a.ravel()),
        r"selector: selector_mean has shape \(60,\), expected \(12, 5\)",
    ),
    "mean a unit short": (
        array("selector_mean", lambda a: a[:-1]),
        r"selector: selector_mean has shape \(11, 5\), expected \(12, 5\)",
    ),
    "std a finger short": (
        array("selector_std", lambda a: a[:, :4]),
        r"selector: selector_std has shape \(12, 4\), expected \(12, 5\)",
    ),
    "std text": (
        array("selector_std", lambda a: a.astype(str)),
        r"selector: selector_std is not a numeric array \(<U",
    ),
    "std bool": (
        array("selector_std", lambda a: a > 0),
        r"selector: selector_std is not a numeric array \(bool\)",
    ),
    "std complex": (
        array("selector_std", lambda a: a + 0j),
        r"selector: selector_std is not a numeric array \(complex128\)",
    ),
    "mean NaN": (array("selector_mean", fill(np.nan)), "selector_mean has a NaN or infinite"),
    "std inf": (array("selector_std", fill(np.inf)), "selector_std has a NaN or infinite"),
    "std zero": (array("selector_std", fill(0.0)), "selector_std has 0.0; a std must be at"),
    "std negative": (array("selector_std", lambda a: -a), "selector_std has -.*; a std must be"),
    "std subnormal": (array("selector_std", fill(1e-320)), "selector_std has 1e-320; a std"),
    "mean huge": (array("selector_mean", fill(1e300)), r"selector_mean has a value beyond \+-1000"),
}


def bad_file(saved: Saved, folder: Path, name: str) -> Path:
    return write(saved, folder, BAD_FIELDS[name][0])


@pytest.mark.parametrize("name", list(BAD_FIELDS))
def test_a_bad_selector_field_is_one_line_naming_it(
    fitted: Saved, tmp_path: Path, name: str
) -> None:
    path = bad_file(fitted, tmp_path, name)
    with pytest.raises(DatabaseError, match=BAD_FIELDS[name][1]) as caught:
        SynergyDatabase.load(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: selector: ") and "\n" not in message, message


# Each of these was read into a model before: all-F failed on its first switch
# mid-stream, a string number streamed as its value, a subnormal std went quiet.
@pytest.mark.parametrize("name", ["unit all fixed", "number a string", "std subnormal"])
def test_fdms_project_auto_refuses_it_with_exit_2(fitted: Saved, tmp_path: Path, name: str) -> None:
    path = bad_file(fitted, tmp_path, name)
    result = run_fdms("project", "--db", str(path), "--synergy", "auto",
                      "--source", "synthetic:switch?realtime=0", "--seconds", "1",
                      timeout=WAIT)  # fmt: skip
    assert result.returncode == 2, result.stderr[-500:]
    assert result.stderr.count("\n") == 1 and f"{path}: selector: " in result.stderr
    assert result.stdout == ""


def selections(model: SelectorModel, database: SynergyDatabase) -> tuple[np.ndarray, list[str]]:
    demo = embedded_demos("train")[0]
    switcher = SynergySwitcher(database, "grasp", 2, demo.postures[0])
    return approximate_with_selector(switcher, model, demo.t, demo.postures)


def test_the_unedited_file_loads_and_selects_exactly_as_the_fit(
    fitted: Saved, tmp_path: Path
) -> None:
    database = SynergyDatabase.load(write(fitted, tmp_path))
    loaded, fit = database.selector, default_selector()
    assert loaded is not None and loaded.to_document("s") == fit.to_document("s")
    assert np.array_equal(loaded.mean, fit.mean) and np.array_equal(loaded.std, fit.std)
    targets, units = selections(loaded, database)
    expected_targets, expected_units = selections(fit, database)
    assert units == expected_units and len(set(units)) > 1  # it does switch
    assert np.array_equal(targets, expected_targets)


def test_lowercase_unit_codes_are_read_as_the_units_they_name(
    fitted: Saved, tmp_path: Path
) -> None:
    """'mmmmm' is MMMMM (the grasp synergy, Kamakura's frequency), not a unit apart."""

    def lower(document: dict, arrays: dict) -> None:
        selector = document["selector"]
        selector["units"] = [code.lower() for code in selector["units"]]
        selector["initial"] = selector["initial"].lower()

    database = SynergyDatabase.load(write(fitted, tmp_path, lower))
    assert database.selector is not None
    assert database.selector.units == default_selector().units
    assert selections(database.selector, database)[1] == selections(default_selector(), database)[1]
