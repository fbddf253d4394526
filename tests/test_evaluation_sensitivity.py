"""``fdms evaluate --sensitivity``: each variant changes what it says, and only that."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
from fdms_cli import run_fdms

from app.evaluation.sensitivity import KEY_LINES, VARIANTS, SensitivityCell, cell_text
from app.sim.model import load_model
from synergies.hand import HAND


@pytest.mark.parametrize("variant", [v for v in VARIANTS if v != "nominal"])
def test_each_variant_changes_one_parameter(variant: str) -> None:
    base, model = load_model("switch"), load_model("switch")
    adjust = VARIANTS[variant]
    assert adjust is not None
    hand = [model.actuator(f"act_{n}").id for n in HAND.joints]
    adjust(model, np.array(hand))
    changed = {
        "friction": not np.array_equal(base.geom_friction, model.geom_friction),
        "cone": base.opt.cone != model.opt.cone,
        "servo": not np.array_equal(base.actuator_forcerange, model.actuator_forcerange),
        "timestep": base.opt.timestep != model.opt.timestep,
    }
    expected = {
        "friction x0.5": "friction",
        "pyramidal cone": "cone",
        "servo force x0.5": "servo",
        "1 ms step": "timestep",
    }[variant]
    assert [k for k, v in changed.items() if v] == [expected]
    if variant == "friction x0.5":
        np.testing.assert_allclose(model.geom_friction[:, 0], 0.5 * base.geom_friction[:, 0])
        np.testing.assert_array_equal(model.geom_friction[:, 1:], base.geom_friction[:, 1:])
    if variant == "servo force x0.5":
        np.testing.assert_allclose(
            model.actuator_forcerange[hand], 0.5 * base.actuator_forcerange[hand]
        )
        arm = [i for i in range(model.nu) if i not in hand]
        np.testing.assert_array_equal(model.actuator_forcerange[arm], base.actuator_forcerange[arm])
    if variant == "pyramidal cone":
        assert model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    if variant == "1 ms step":
        assert model.opt.timestep == pytest.approx(0.001)


def test_a_cell_names_its_failures() -> None:
    cell = SensitivityCell("switch", "raw", "nominal", {"ok": 7, "slipped": 3})
    assert cell_text(cell) == "70 % (3 slipped)"
    assert cell_text(SensitivityCell("switch", "raw", "nominal", {"ok": 2})) == "100 %"


def test_the_command_writes_every_cell(tmp_path) -> None:
    result = run_fdms(
        "evaluate", "--sensitivity", "--task", "spray", "--demos", "1", "--workers", "1",
        "-o", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    document = json.loads((tmp_path / "sensitivity.json").read_text())
    cells = document["cells"]
    assert len(cells) == len(KEY_LINES["spray"]) * len(VARIANTS)
    assert all(c["trials"] == 1 and sum(c["causes"].values()) == 1 for c in cells)
    table = (tmp_path / "sensitivity.md").read_text()
    for variant in VARIANTS:
        assert variant in table
    assert "raw demonstration" in result.stdout
