"""Operator styles (synergies/datasets/styles.py): the default changes nothing, each
style changes what it says and nothing else, bad styles and names are refused."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from synergies.datasets import demos
from synergies.datasets.styles import (
    COUPLING,
    STYLES,
    Style,
    load_style_demo,
    style_demo_names,
    style_demos,
)
from synergies.errors import FdmsError, UnknownNameError
from synergies.hand import HAND

# Every embedded demo of the task as generated before the styles existed: a SHA-256
# (first 16 hex digits) of what is exact on any machine (names, lengths, phases) and
# sums of the numbers (times, postures, and postures and palm path weighted by sample
# index, so a shuffle shows). The numbers are compared within rounding: another CPU's
# NumPy and OpenBLAS kernels move them in the last bits (docs/data.md, "Bits hold on
# one kind of machine"), a change of a script or constant by far more. A deliberate
# change of a task's script or constants changes them: update them here with the new
# values.
DEMO_FINGERPRINTS = {
    "switch": ("1e0ff12ef1665e6e", (38559.36, 102397.446270406, 38081532.9730688, 514462.999252027)),
    "scissors": ("51ef014a916c9713", (88664.99, 147774.924753288, 77091866.3376605, -10530.1247596594)),
    "spray": ("27c992dc5b0af22b", (35575.05, 85852.4303355844, 30971513.8208653, 475250.544966793)),
    # the 48 g steel pen's demonstration (issue 17)
    "pen": ("0308c72bc75a377f", (54454.96, 136082.508912029, 58771749.0121553, 711419.962110442)),
}  # fmt: skip


def fingerprint(task: str, make) -> tuple[str, np.ndarray, str]:
    """The exact digest, the sums, and a digest of every bit (to compare within a run)."""
    exact, bits = hashlib.sha256(), hashlib.sha256()
    sums = np.zeros(4)
    for name in (n for n in demos.demo_names() if n.startswith(f"{task}-")):
        demo = make(name)
        exact.update(f"{name}|{len(demo.t)}|{demo.phases!r}".encode())
        w = np.arange(1, len(demo.t) + 1)[:, None]
        palm = 0.0 if demo.palm_offset is None else float((w * demo.palm_offset).sum())
        sums += [demo.t.sum(), demo.postures.sum(), (w * demo.postures).sum(), palm]
        for array in (demo.t, demo.postures, demo.palm_offset):
            bits.update(b"" if array is None else array.tobytes())
    return exact.hexdigest()[:16], sums, exact.hexdigest() + bits.hexdigest()


@pytest.mark.parametrize("task", demos.TASKS)
def test_the_default_style_reproduces_the_embedded_demos(task):
    exact, sums, bits = fingerprint(task, demos.load_demo)
    assert exact == DEMO_FINGERPRINTS[task][0]
    np.testing.assert_allclose(sums, DEMO_FINGERPRINTS[task][1], rtol=1e-12)
    # The default style is the embedded generator itself: bit for bit, in one run.
    styled = fingerprint(task, lambda n: demos.generate_demo(n, task, n, Style()))
    assert styled[2] == bits


def generated(name: str, style: Style) -> demos.Demo:
    return demos.generate_demo(name, name.split("-")[0], name, style)


def unclamped(*postures: np.ndarray) -> np.ndarray:
    """Samples and joints strictly inside the joint limits in every posture array."""
    inside = np.ones(postures[0].shape, dtype=bool)
    for q in postures:
        inside &= (q > HAND.lower + 1e-9) & (q < HAND.upper - 1e-9)
    return inside


@pytest.mark.parametrize("factor", [1.3, 0.7])
def test_timing_scales_every_phase(factor):
    base = demos.load_demo("switch-eval-3")
    styled = generated("switch-eval-3", Style("t", timing=factor))
    assert [p for p, _ in styled.phases] == [p for p, _ in base.phases]
    # Each of the ten moves is rounded to whole samples: half a sample each at most.
    assert abs(len(styled.t) - factor * len(base.t)) <= 10
    starts = np.array([s for _, s in styled.phases[1:]]) / np.array([s for _, s in base.phases[1:]])
    assert np.all(np.abs(starts - factor) < 0.03)


def test_an_uneven_style_varies_each_move_within_30_percent():
    base = demos.load_demo("pen-eval-1")
    styled = generated("pen-eval-1", Style("u", timing_spread=0.3))
    lengths = np.diff([s for _, s in base.phases] + [len(base.t)])
    styled_lengths = np.diff([s for _, s in styled.phases] + [len(styled.t)])
    ratio = styled_lengths / lengths
    assert np.all((ratio > 0.65) & (ratio < 1.35)) and np.ptp(ratio) > 0.1


def test_amplitude_scales_the_distance_from_the_start():
    clean = generated("spray-eval-2", Style("c", tremor=0.0))
    large = generated("spray-eval-2", Style("l", tremor=0.0, amplitude=1.25))
    start = clean.postures[0]
    inside = unclamped(large.postures)
    assert inside.mean() > 0.5  # thumb_mcp rests on its lower limit
    expected = start + 1.25 * (clean.postures - start)
    assert np.allclose(large.postures[inside], expected[inside], atol=1e-12)


def test_tremor_scales_the_generators_tremor_only():
    clean = generated("switch-eval-0", Style("c", tremor=0.0)).postures
    normal = demos.load_demo("switch-eval-0").postures
    strong = generated("switch-eval-0", Style("s", tremor=3.0)).postures
    inside = unclamped(clean, normal, strong)
    assert np.allclose((strong - clean)[inside], 3 * (normal - clean)[inside], atol=1e-12)
    assert 0.002 < np.std((normal - clean)[inside]) < 0.01  # "about 5 mrad"


def test_coupling_drags_the_neighbours_of_a_finger_that_moves_alone():
    style = Style("k", coupling=0.2)
    path = np.full((3, HAND.n_joints), 0.5)
    index_mcp, middle_mcp = HAND.joint_index("index_mcp"), HAND.joint_index("middle_mcp")
    path[1:, index_mcp] += 0.5  # the index MCP flexes 0.5 rad, nothing else moves
    out = style.perform(path, np.zeros((2, HAND.n_joints)))
    moved = out[2] - path[0]
    assert moved[middle_mcp] == pytest.approx(0.2 * 0.5)  # the neighbour follows 20 %
    assert moved[HAND.joint_index("thumb_mcp")] == pytest.approx(0.5 * 0.2 * 0.5)
    assert moved[index_mcp] == pytest.approx(0.5 - 1.5 * 0.2 * 0.5)  # held back a little
    assert moved[HAND.joint_index("ring_mcp")] == 0.0  # not a neighbour
    assert moved[HAND.joint_index("thumb_rot")] == 0.0
    # Fingers closing together are not changed.
    together = np.full((2, HAND.n_joints), 0.5)
    together[1, 1:] += 0.4  # every flexion joint (all but thumb_rot) by the same angle
    assert np.allclose(style.perform(together, np.zeros((1, HAND.n_joints))), together)
    assert np.allclose(COUPLING, COUPLING.T) and np.allclose(COUPLING.sum(axis=1), 0.0)


def test_offsets_shift_every_sample_by_a_constant():
    base = demos.load_demo("scissors-eval-4").postures
    style = STYLES["offset"]
    styled = load_style_demo("scissors-style-offset-4").postures
    inside = unclamped(base, styled)
    shift = np.broadcast_to(np.asarray(style.offsets_rad), base.shape)
    assert np.allclose((styled - base)[inside], shift[inside], atol=1e-12)


def test_a_style_demo_is_the_eval_demo_performed_in_the_style():
    styled = load_style_demo("pen-style-tremor-7")
    assert styled.name == "pen-style-tremor-7" and styled.task == "pen"
    again = generated("pen-eval-7", STYLES["tremor"])
    assert np.array_equal(styled.postures, again.postures)
    assert np.array_equal(styled.arm_path, demos.load_demo("pen-eval-7").arm_path)
    assert len(style_demo_names()) == len(STYLES) * len(demos.TASKS) * demos.EVAL_COUNT
    assert not any("-train-" in n or "-eval-" in n for n in style_demo_names())
    assert [d.name for d in style_demos("spray", "fast", 2)] == [
        "spray-style-fast-0",
        "spray-style-fast-1",
    ]


@pytest.mark.parametrize(
    "name",
    [
        "switch-style-slow-10",
        "switch-eval-0",
        "knife-style-slow-0",
        "switch-style-x-0",
        "switch-style-slow",
        "switch-style-slow-0-1",
    ],  # fmt: skip
)
def test_unknown_style_demo_names_are_refused(name):
    with pytest.raises(UnknownNameError):
        load_style_demo(name)


def test_style_demos_refuse_bad_task_count_and_style():
    with pytest.raises(UnknownNameError):
        style_demos("knife", "slow")
    with pytest.raises(FdmsError):
        style_demos("switch", "slow", demos.EVAL_COUNT + 1)
    with pytest.raises(UnknownNameError):
        style_demos("switch", "sloppy")


@pytest.mark.parametrize(
    "change",
    [
        {"name": "Slow"}, {"name": "a-b"}, {"name": ""}, {"name": "eval"}, {"name": "train"},
        {"timing": 0.4}, {"timing": 2.1}, {"timing": float("nan")}, {"timing": "1"},
        {"timing_spread": -0.1}, {"timing_spread": 0.6}, {"amplitude": 0.4},
        {"amplitude": 1.6}, {"tremor": -1.0}, {"tremor": float("inf")}, {"coupling": 0.6},
        {"coupling": -0.1}, {"offsets_rad": (0.0,) * 9}, {"offsets_rad": (0.4,) * 10},
        {"offsets_rad": (float("nan"),) * 10}, {"timing": 10**400}, {"tremor": -10**400},
        {"offsets_rad": (10**400,) * 10},
    ],
)  # fmt: skip
def test_bad_style_fields_are_refused(change):
    with pytest.raises(FdmsError):
        Style(**change)


def test_every_named_style_differs_from_the_default_and_says_how():
    for name, style in STYLES.items():
        assert style.name == name and style != Style(name)
        assert style.description != Style().description
    assert Style().description.startswith("none")
