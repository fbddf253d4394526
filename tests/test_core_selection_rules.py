"""The selector's published rules, pinned by literals from the docs.

docs/reproduction.md and docs/results/auto.md publish a 150 ms causal window, a 300 ms
minimum dwell, a switching posterior of 0.6, the fit on the 40 *training* demos (the
evaluation demos held out) and a median switch latency goal of 200 ms. Every number
below is written out, never imported, so changing a constant in the code fails a test
instead of moving the test with it; each threshold is probed on both sides.
"""

from __future__ import annotations

import numpy as np
import pytest

from synergies.datasets import demos as demo_data
from synergies.hand import HAND
from synergies.selection import SelectorModel, UnitSelector, motion_features
from synergies.selection_fit import (
    LabelledDemo,
    _batch_decisions,
    _fitted_on_embedded,
    default_selector,
    embedded_demos,
    fit_selector,
    score_model,
)

RATE = 100.0
WINDOW_S = 0.15  # docs: "150 ms causal window"
DWELL_S = 0.3  # docs: "300 ms minimum dwell"
SWITCH_P = 0.6  # docs/results/auto.md: "switch posterior >= 0.6"
LATENCY_GOAL_MS = 200.0  # docs/results/auto.md: "median switch latency <= 200 ms"
ONE_SAMPLE_S = 1.0 / RATE


@pytest.fixture(scope="module")
def model() -> SelectorModel:
    return default_selector()


def ramps(segments: list[tuple[float, tuple[str, ...]]]) -> tuple[np.ndarray, np.ndarray]:
    """A posture stream at 100 Hz: per segment (seconds, fingers), the named fingers'
    joints flex at 1 rad/s, the others hold still (no noise: the rule alone acts)."""
    t, rows = [], []
    q = np.full(HAND.n_joints, 0.5)
    for seconds, fingers in segments:
        for _ in range(int(round(seconds * RATE))):
            for finger in fingers:
                q[list(HAND.finger_joint_indices(finger))] += 1.0 / RATE
            rows.append(q.copy())
            t.append(len(t) / RATE)
    return np.array(t), np.array(rows)


def online_switches(model: SelectorModel, t: np.ndarray, q: np.ndarray) -> list[dict]:
    """Per sample: the active unit, the posterior's leader and its probability."""
    selector = UnitSelector(model, t=float(t[0]))
    out = []
    for ti, qi in zip(t, q, strict=True):
        result = selector.update(qi, float(ti))
        leader, p = selector.top(1)[0]
        out.append({"t": float(ti), "unit": result.unit, "switched": result.switched,
                    "leader": leader, "p": p, "evidence": result.evidence})  # fmt: skip
    return out


def switch_times(units: list[str], t: np.ndarray) -> list[tuple[float, str]]:
    return [(float(t[i]), units[i]) for i in range(1, len(units)) if units[i] != units[i - 1]]


def test_the_design_constants_are_the_published_ones(model):
    assert model.window_s == WINDOW_S
    assert model.dwell_s == DWELL_S
    assert model.switch_p == SWITCH_P
    assert model.activity_rad == 0.04  # docs/results/auto.md: "activity threshold 0.04 rad"


# -- the window: a step is evidence for exactly 150 ms ---------------------------------
def test_a_step_is_motion_for_150_ms_and_then_not(model):
    """One posture step of the thumb at 1.00 s: q(t) - q(t - 150 ms) sees it from 1.00 s
    until 1.14 s, and no longer at 1.16 s (a 300 ms window would still see it)."""
    t = np.arange(300) / RATE
    q = np.full((len(t), HAND.n_joints), 0.5)
    q[100:, list(HAND.finger_joint_indices("thumb"))] += 0.3
    motion = motion_features(t, q, model.window_s)
    at = {round(float(ti), 2): m for ti, m in zip(t, motion, strict=True)}
    assert np.isnan(at[0.14][0]) and np.isfinite(at[0.16][0])  # the window fills at 150 ms
    assert at[0.99][0] == 0.0 and at[1.0][0] > 0.4 and at[1.14][0] > 0.4
    assert at[1.16][0] == 0.0
    # The online selector: evidence while the step is in the window, none after.
    rows = {round(r["t"], 2): r for r in online_switches(model, t, q)}
    assert not rows[0.99]["evidence"]
    assert rows[1.0]["evidence"] and rows[1.14]["evidence"]
    assert not rows[1.16]["evidence"] and not rows[1.5]["evidence"]


# -- the switching posterior: 0.6 -------------------------------------------------------
def test_the_switch_comes_when_the_leader_reaches_0_6_not_before(model):
    """A slow posterior (temperature 0.01) so the thumb's unit leads for several samples
    before it reaches 0.6: no switch while it leads below 0.6, a switch at the first
    sample at or above it. Raising the threshold (0.95) or lowering it fails."""
    slow = model.with_params(temperature=0.01)
    t, q = ramps([(1.0, ()), (3.0, ("thumb",))])
    rows = online_switches(slow, t, q)
    first = next(i for i, r in enumerate(rows) if r["switched"])
    assert rows[first]["unit"] == "MFFFF"
    assert SWITCH_P <= rows[first]["p"] < SWITCH_P + 0.05
    leading_below = [r for r in rows[:first] if r["leader"] == "MFFFF" and r["p"] > 0.5]
    assert leading_below, "the test needs samples where MFFFF leads below the threshold"
    assert all(r["p"] < SWITCH_P and r["unit"] == "MMMMM" for r in leading_below)
    assert max(r["p"] for r in leading_below) > SWITCH_P - 0.05  # just below: both sides
    # The vectorised rule the fit and the evaluation use switches at the same sample.
    demo = LabelledDemo("ramp", t, q, ("MMMMM",) * len(t))
    decided = [slow.units[i] for i in _batch_decisions(slow, [demo])[0]]
    assert decided == [r["unit"] for r in rows]


# -- the dwell: 300 ms between switches ------------------------------------------------
@pytest.mark.parametrize("path", ["online", "vectorised"])
def test_a_second_switch_within_300_ms_waits_for_the_dwell(model, path):
    """Rest, the thumb for 0.1 s (switch to MFFFF), then the index alone: FMFFF leads
    with >= 0.6 well within 300 ms of the first switch, is suppressed until the dwell
    has passed, and switched to at 300 ms (within one sample) -- not later."""
    t, q = ramps([(1.0, ()), (0.1, ("thumb",)), (1.0, ("index",)), (0.5, ())])
    rows = online_switches(model, t, q)
    if path == "online":
        units = [r["unit"] for r in rows]
    else:
        demo = LabelledDemo("ramp", t, q, ("MMMMM",) * len(t))
        units = [model.units[i] for i in _batch_decisions(model, [demo])[0]]
    switches = switch_times(units, t)
    assert [u for _, u in switches] == ["MFFFF", "FMFFF"]
    (t1, _), (t2, _) = switches
    attempts = [r for r in rows if t1 < r["t"] < t2 and r["leader"] == "FMFFF"
                and r["p"] >= SWITCH_P]  # fmt: skip
    assert attempts and attempts[0]["t"] - t1 < DWELL_S - 0.05  # suppressed, not just late
    assert DWELL_S - ONE_SAMPLE_S <= t2 - t1 <= DWELL_S + ONE_SAMPLE_S + 1e-9


def test_without_the_second_motion_there_is_no_second_switch(model):
    """The other side of the dwell case: the same stream with the index still makes one
    switch only (so the FMFFF switch above comes from the index, released by the dwell)."""
    t, q = ramps([(1.0, ()), (0.1, ("thumb",)), (1.5, ())])
    units = [r["unit"] for r in online_switches(model, t, q)]
    assert [u for _, u in switch_times(units, t)] == ["MFFFF"]


# -- the fit sees training demos only ---------------------------------------------------
def test_the_default_selector_is_the_fit_on_the_training_split(model):
    train = embedded_demos("train")
    assert len(train) == 40 and all("-train-" in d.name for d in train)
    on_train = fit_selector(model.units, train)
    on_eval = fit_selector(model.units, embedded_demos("eval"))
    assert np.array_equal(model.mean, on_train.mean) and np.array_equal(model.std, on_train.std)
    assert model.to_document("x") == on_train.to_document("x")
    assert not np.array_equal(model.mean, on_eval.mean)  # the comparison can tell them apart


def test_fitting_the_default_selector_reads_no_evaluation_demo(monkeypatch):
    read: list[str] = []
    original = demo_data.load_demo

    def recording_load(name: str) -> demo_data.Demo:
        read.append(name)
        return original(name)

    monkeypatch.setattr(demo_data, "load_demo", recording_load)
    _fitted_on_embedded.cache_clear()
    try:
        default_selector()
    finally:
        _fitted_on_embedded.cache_clear()  # the next caller fits without the spy
    assert read and sorted(read) == sorted(n for n in demo_data.demo_names() if "-train-" in n)


# -- latency on the held-out demos ------------------------------------------------------
def test_median_latency_on_the_evaluation_demos_is_under_the_200_ms_goal(model):
    score = score_model(model, embedded_demos("eval"))
    assert score.missed_changes == 0
    assert score.median_latency_ms is not None and score.median_latency_ms < LATENCY_GOAL_MS
    assert score.accuracy >= 0.90 and score.false_per_minute <= 1.0  # the other goals
