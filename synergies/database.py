"""The synergy database of the Switching Synergy Framework.

A database holds named synergies -- ``grasp``, ``fdms:MMFFF``, ``task:scissors`` --
each with its PCA mode, the hash of the data it was fitted on and its fitted
arrays, plus the grasp posture set so that any FDMS can be rebuilt on demand (the
dashboard's M/F toggles do that).

On disk a database is two files with one stem: ``NAME.yaml`` or ``NAME.yml`` (names,
kinds, units, each synergy's joint names, modes, hashes, the key of every array and,
under ``layout``, what each array's rows and columns are) and ``NAME.npz`` beside it (the
float64 arrays, uncompressed, keyed by synergy name: ``grasp/components``,
``fdms:MMFFF/mean``, ...). NPZ keeps the IEEE-754 bits, so save -> load is bit-exact;
YAML stays small and readable. Reading one without this package::

    doc = yaml.safe_load(open("db.yaml")); npz = np.load("db.npz")
    entry = next(e for e in doc["synergies"] if e["name"] == "fdms:MMFFF")
    S = npz[entry["arrays"]["components"]][:, :2]  # 2 PCs; rows: entry["joints"]
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import get_args

import numpy as np
import yaml

from synergies.arrayfile import read_npz
from synergies.atomicfile import write_files
from synergies.errors import (
    DatabaseError,
    FdmsError,
    FdmsRuntimeError,
    UnknownSynergyError,
    first_line,
)
from synergies.hand import HAND, HandDescription
from synergies.pca import PCAFit, check_mode
from synergies.selection import SelectorModel
from synergies.synergy import (
    Kind,
    Synergy,
    data_hash,
    fit_fdms,
    fit_grasp_synergy,
    fit_task_synergy,
)
from synergies.textfile import read_yaml_file, shown
from synergies.units import FunctionUnit, parse_unit, standard_units

KINDS: tuple[str, ...] = get_args(Kind)  # what a file may name a synergy's kind
FORMAT = "fdms-synergy-database"
# Version 2 keys the arrays by synergy name, lists each synergy's joints and writes the
# layout below into the file; version 1 (arrays ``s<i>_mean`` ... by position) loads too.
VERSION = 2
GRASP_POSTURES_KEY = "grasp_postures"
# Written into every file, so a reader with plain numpy + yaml needs nothing else.
LAYOUT: dict[str, str] = {
    "grasp_postures": "(n_postures, 10) float64, radians; rows are postures, columns the "
    "joints in grasp_postures_joints",
    "mean": "(n_joints,) float64, radians: the centre of the fitted postures, one entry per "
    "joint of the synergy's joints list, in that order",
    "eigenvalues": "(n_joints,) float64, rad^2, descending",
    "components": "(n_joints, n_joints) float64; COLUMN i is the unit eigenvector of "
    "eigenvalue i (rows follow the synergy's joints list), so the first k PCs are "
    "components[:, :k]: S = components[:, :k]",
    "projection": "centred: p_hat = mean + S S^T (p - mean); paper: p_hat = S S^T p; on the "
    "synergy's joints only, the other joints hold their lock posture",
}


def _grasp_postures(arrays: dict[str, np.ndarray], hand: HandDescription) -> np.ndarray:
    """The stored grasp posture set, checked (an FdmsError the loader names the file in)."""
    postures = arrays[GRASP_POSTURES_KEY]
    expected = f"(n_postures, {hand.n_joints})"
    if postures.dtype.kind not in "fiu" or postures.ndim != 2 or postures.shape[1] != hand.n_joints:
        raise FdmsError(
            f"{GRASP_POSTURES_KEY} has shape {postures.shape} of {postures.dtype}, expected "
            f"{expected} numbers"
        )
    if postures.shape[0] < 2:
        raise FdmsError(f"{GRASP_POSTURES_KEY} has {postures.shape[0]} postures, PCA needs 2")
    if not np.all(np.isfinite(postures)):
        raise FdmsError(f"{GRASP_POSTURES_KEY} has a NaN or infinite value")
    return postures.astype(float)


def _selector(document: object, arrays: dict[str, np.ndarray]) -> SelectorModel:
    """The stored selector; its numbers and arrays come from the file, so any error in
    reading them is one line (an FdmsError the loader names the file in)."""
    try:
        return SelectorModel.from_document(document, arrays)
    except FdmsError:
        raise
    except (ValueError, OverflowError, IndexError) as err:  # one its checks did not foresee
        raise FdmsError(f"selector: malformed ({first_line(err):.100})") from None


def database_paths(path: str | Path) -> tuple[Path, Path]:
    """The YAML file and the NPZ beside it that a database saved as ``path`` is: the
    path as given when it ends in .yaml or .yml (the user named that file), else with
    .yaml (``db`` -> ``db.yaml``); its NPZ is the same stem with .npz."""
    yaml_path = Path(path)
    if yaml_path.suffix.lower() not in (".yaml", ".yml"):
        yaml_path = yaml_path.with_suffix(".yaml")
    return yaml_path, yaml_path.with_suffix(".npz")


def array_keys(name: str) -> dict[str, str]:
    """The NPZ keys of one synergy's arrays: ``grasp/mean``, ``fdms:MMFFF/components`` ..."""
    return {part: f"{name}/{part}" for part in ("mean", "eigenvalues", "components")}


def _entry_array_keys(entry: dict, version: int) -> dict[str, str]:
    if version == 1:  # arrays by position: "arrays: s3" -> s3_mean, s3_eigenvalues, ...
        prefix = _name(entry["arrays"], "arrays")
        return {part: f"{prefix}_{part}" for part in ("mean", "eigenvalues", "components")}
    keys = entry["arrays"]
    if not isinstance(keys, dict):
        raise TypeError(f"'arrays' of synergy {shown(entry.get('name'))} is not a mapping")
    return {
        part: _name(keys[part], f"arrays {part}") for part in ("mean", "eigenvalues", "components")
    }


def _listed(names: object) -> str:
    """Names from the file for a message: joined when they are a list of strings, else
    shown cut short (an alias tree's str() never ends)."""
    if isinstance(names, list) and all(isinstance(n, str) for n in names):
        return shown(", ".join(names))[1:-1]  # cut short too: a list can be long
    return shown(names)


def _name(value: object, what: str) -> str:
    """A name from the file (an array key): a string, never str() of a structure (an
    alias tree's repr never ends)."""
    if not isinstance(value, str):
        raise FdmsError(f"{what} must be a name, got {shown(value)}")
    return value


@dataclass
class SynergyDatabase:
    grasp_postures: np.ndarray
    mode: str = "centred"
    synergies: dict[str, Synergy] = field(default_factory=dict)
    # The automatic unit selector (synergies/selection.py); saved as its own section.
    selector: SelectorModel | None = None
    # The hand whose joint space the postures and synergies are in.
    hand: HandDescription = field(default=HAND, repr=False, compare=False)
    _hash_cache: dict[str, str] = field(default_factory=dict, repr=False, compare=False)

    # -- building -------------------------------------------------------------
    @classmethod
    def build(
        cls,
        grasp_postures: np.ndarray,
        demos: dict[str, list[np.ndarray]] | None = None,
        mode: str = "centred",
        units: Iterable[FunctionUnit] | None = None,
        *,
        hand: HandDescription = HAND,
    ) -> SynergyDatabase:
        """Grasp synergy, the FDMS of every unit (default: the hand's standard units),
        and one task synergy per demo set; postures are in ``hand``'s joint space."""
        check_mode(mode)
        db = cls(np.array(grasp_postures, dtype=float), mode, hand=hand)
        db.add(fit_grasp_synergy(db.grasp_postures, mode, hand=hand))
        for unit in standard_units(hand) if units is None else units:
            db.add(fit_fdms(db.grasp_postures, parse_unit(unit, hand), mode,
                            source_hash=db.grasp_hash))  # fmt: skip
        for task, sequences in (demos or {}).items():
            db.add(fit_task_synergy(task, sequences, mode, hand=hand))
        return db

    @classmethod
    def build_default(
        cls, mode: str = "centred", *, hand: HandDescription = HAND
    ) -> SynergyDatabase:
        """The database on the embedded data: Feix grasps and the task demonstrations
        (for another hand, both mapped through its hand mapping)."""
        from synergies.datasets import default_task_training_sets, grasp_set, hand_grasp_set

        if hand is HAND:
            return cls.build(grasp_set(), default_task_training_sets(), mode)
        demos = {
            task: [hand.from_human(d) for d in sequences]
            for task, sequences in default_task_training_sets().items()
        }
        return cls.build(hand_grasp_set(hand), demos, mode, hand=hand)

    @property
    def grasp_hash(self) -> str:
        """SHA-256 of the grasp posture set, computed once."""
        cached = self._hash_cache.get("grasp")
        if cached is None:
            cached = self._hash_cache["grasp"] = data_hash(self.grasp_postures)
        return cached

    def add(self, synergy: Synergy) -> None:
        self.synergies[synergy.name] = synergy

    # -- lookup ---------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.synergies)

    def get(self, name: str) -> Synergy:
        try:
            return self.synergies[name]
        except KeyError:
            pass
        if name.startswith("fdms:"):
            # Any valid unit is available: fit it from the grasp set on first use.
            return self.fdms(name.split(":", 1)[1])
        raise UnknownSynergyError(name, self.names)

    def fdms(self, unit: str | FunctionUnit) -> Synergy:
        """The FDMS of ``unit``, fitted on the grasp posture set and cached."""
        parsed = parse_unit(unit, self.hand)
        name = f"fdms:{parsed.code}"
        if name not in self.synergies:
            self.add(fit_fdms(self.grasp_postures, parsed, self.mode, source_hash=self.grasp_hash))
        return self.synergies[name]

    def auto_selector(self) -> SelectorModel:
        """The stored selector, else one over this database's units (grasp = MMMMM, each
        FDMS with joints) fitted on the embedded training demos."""
        if self.selector is None:
            from synergies.selection_fit import default_selector

            if self.hand is not HAND:
                raise FdmsError(
                    f"automatic unit selection is trained on the paper's hand's labelled "
                    f"demonstrations; it is not available for hand {self.hand.name!r}"
                )

            units = (s.unit.code for s in self.synergies.values() if s.kind != "task")
            self.selector = default_selector(tuple(dict.fromkeys(u for u in units if "M" in u)))
        return self.selector

    # -- persistence ----------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        yaml_path, npz_path = database_paths(path)
        arrays: dict[str, np.ndarray] = {GRASP_POSTURES_KEY: self.grasp_postures}
        entries = []
        for syn in self.synergies.values():
            keys = array_keys(syn.name)
            arrays[keys["mean"]] = syn.pca.mean
            arrays[keys["eigenvalues"]] = syn.pca.eigenvalues
            arrays[keys["components"]] = syn.pca.components
            entries.append(
                {
                    "name": syn.name,
                    "kind": syn.kind,
                    "unit": syn.unit.code,
                    "joints": list(syn.joint_names),
                    "mode": syn.pca.mode,
                    "n_samples": syn.pca.n_samples,
                    "source_hash": syn.source_hash,
                    "arrays": keys,
                }
            )
        document = {
            "format": FORMAT,
            "version": VERSION,
            "mode": self.mode,
            "arrays": npz_path.name,
            "layout": self._layout(),
            "grasp_postures_joints": list(self.hand.joints),
            "grasp_postures_hash": self.grasp_hash,
            "synergies": entries,
        }
        if self.hand is not HAND:  # the paper's files stay as they were
            document["hand"] = self.hand.name
        if self.selector is not None:
            document["selector"] = self.selector.to_document("selector")
            arrays.update(self.selector.arrays("selector"))
        # Both files are checked, then written under temporary names and renamed at the
        # end: a directory in the way of either, or a failure, writes neither.

        def write_npz(temporary: Path) -> None:
            with open(temporary, "wb") as handle:  # a handle: given a name, numpy adds .npz
                np.savez(handle, **arrays)  # type: ignore[arg-type]

        def write_yaml(temporary: Path) -> None:
            temporary.write_text(yaml.safe_dump(document, sort_keys=False))

        write_files(
            [(npz_path, write_npz), (yaml_path, write_yaml)],
            refused=DatabaseError,
            failed=FdmsRuntimeError,  # the world failing (a full disk): exit 1
            make_dirs=True,
        )
        return yaml_path

    def _layout(self) -> dict[str, str]:
        layout = dict(LAYOUT)
        if self.hand is not HAND:
            layout[GRASP_POSTURES_KEY] = layout[GRASP_POSTURES_KEY].replace(
                "(n_postures, 10)", f"(n_postures, {self.hand.n_joints})"
            )
        return layout

    @classmethod
    def load(cls, path: str | Path, *, hand: HandDescription = HAND) -> SynergyDatabase:
        """Read a database; its postures must be over ``hand``'s joints."""
        yaml_path = Path(path)
        if not yaml_path.is_file():
            raise DatabaseError(f"{yaml_path}: no such synergy database file")
        # not /dev/zero, nor a FIFO, nor nested too deeply
        document = read_yaml_file(
            yaml_path, lambda problem: DatabaseError(f"{yaml_path}: {problem}")
        )
        if not isinstance(document, dict) or document.get("format") != FORMAT:
            raise DatabaseError(f"{yaml_path}: not a synergy database (format: {FORMAT} missing)")
        version = document.get("version")
        if version not in (1, VERSION):
            raise DatabaseError(f"{yaml_path}: unsupported version {shown(version)}")
        arrays_name = document.get("arrays", "")
        if not isinstance(arrays_name, str):  # str() of an alias tree never ends
            raise DatabaseError(
                f"{yaml_path}: arrays must be a file name, got {shown(arrays_name)}"
            )
        npz_path = yaml_path.parent / arrays_name
        # A regular file within bounds, its members checked before they are decompressed
        arrays = read_npz(
            npz_path,
            lambda problem: DatabaseError(
                f"{npz_path}: cannot read the database arrays ({problem})"
            ),
        )
        joints = document.get("grasp_postures_joints")
        if joints is not None and (not isinstance(joints, list) or tuple(joints) != hand.joints):
            raise DatabaseError(
                f"{yaml_path}: fitted over other joints than hand {hand.name!r} has "
                f"({len(joints) if isinstance(joints, list) else '?'} joints, not "
                f"{hand.n_joints}); give the hand it was fitted for (--hand FILE)"
            )
        try:
            db = cls(_grasp_postures(arrays, hand), check_mode(document["mode"]), hand=hand)
            if db.grasp_hash != document["grasp_postures_hash"]:
                raise DatabaseError(
                    f"{npz_path}: grasp postures do not match the sha256 in {yaml_path.name}"
                )
            for entry in document["synergies"]:
                keys = _entry_array_keys(entry, version)
                unit = parse_unit(entry["unit"], hand)
                pca = PCAFit.from_arrays(
                    entry["mode"],
                    {part: arrays[key] for part, key in keys.items()},
                    entry["n_samples"],
                    unit.n_joints,
                    f"synergy {shown(entry['name'])}",
                )
                kind = _name(entry["kind"], "synergy kind")
                if kind not in KINDS:
                    raise FdmsError(
                        f"synergy kind must be one of {', '.join(KINDS)}, got {kind!r:.40}"
                    )
                synergy = Synergy(
                    _name(entry["name"], "synergy name"),
                    kind,  # type: ignore[arg-type]
                    unit,
                    pca,
                    _name(entry["source_hash"], "synergy source_hash"),
                )
                if "joints" in entry and tuple(entry["joints"]) != synergy.joint_names:
                    raise DatabaseError(
                        f"{yaml_path}: synergy {synergy.name!r} lists joints "
                        f"{_listed(entry['joints'])}; its unit "
                        f"{synergy.unit.code} has {', '.join(synergy.joint_names)}"
                    )
                if synergy.kind in ("grasp", "fdms") and synergy.source_hash != db.grasp_hash:
                    raise DatabaseError(
                        f"{yaml_path}: synergy {synergy.name!r} was fitted on other data than "
                        "the database's grasp postures (sha256 mismatch)"
                    )
                db.add(synergy)
            if "selector" in document:
                db.selector = _selector(document["selector"], arrays)
        except (KeyError, TypeError) as err:
            raise DatabaseError(f"{yaml_path}: missing or malformed field {err}") from None
        except DatabaseError:
            raise
        except FdmsError as err:
            raise DatabaseError(f"{yaml_path}: {err}") from None
        return db
