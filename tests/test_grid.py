"""The task grid (``evaluation.grid``): its cells over an envelope, and the verdict of a
cell on each of its criteria."""

from __future__ import annotations

import pytest

from tendon_walker_env.evaluation import grid
from tendon_walker_env.evaluation.evaluator import Evaluation

METRICS = (
    "fell",
    "cost_of_transport",
    "recovery_ratio",
    "recovery_ratio_cavagna",
    "speed_error_rms_mps",
    "distance_ratio",
    "tracking_rms_rad",
)


def _evaluation(policy_changes=None, policy_distances=(1.0, 1.02)):
    nominal = {
        "fell": 0.0,
        "cost_of_transport": 1.0,
        "recovery_ratio": 0.4,
        "recovery_ratio_cavagna": 0.3,
        "speed_error_rms_mps": 0.3,
        "distance_ratio": 0.9,
        "tracking_rms_rad": 0.05,
    }
    policy = {**nominal, "cost_of_transport": 0.5, "recovery_ratio": 0.5}
    policy.update(policy_changes or {})
    episodes = tuple({**policy, "distance_ratio": d} for d in policy_distances)
    policy["fell"] = sum(e["fell"] for e in episodes) / len(episodes)
    return Evaluation(
        steps=100,
        seeds=(2_000_000, 2_000_001),
        policy=policy,
        nominal=nominal,
        policy_episodes=episodes,
        nominal_episodes=(nominal, nominal),
    )


def test_the_cells_span_the_envelope():
    envelope = grid.Envelope(0.2, 1.4, 1.2)
    cells = grid.grid_cells(envelope)
    assert len(cells) == 9 and len({c.name for c in cells}) == 9
    alternating = [c for c in cells if c.env_kwargs["speed_profile"] == "alternating"]
    assert [c.env_kwargs["accel_mps2"] for c in alternating] == [0.3, 0.5, 0.7, 1.0]
    steady = [c.env_kwargs for c in cells if c.env_kwargs["speed_profile"] == "single"]
    assert [k["speed_mps"] for k in steady] == pytest.approx([0.2, 0.8, 1.4])
    assert all(k["accel_mps2"] == 0.0 for k in steady)
    for cell in cells:
        kwargs = cell.env_kwargs
        assert (kwargs["speed_min_mps"], kwargs["speed_max_mps"]) == (0.2, 1.4)
        assert kwargs["command_profiles"] == ()  # a cell is one pattern, not a draw
    others = [c.env_kwargs for c in cells if c.env_kwargs["speed_profile"] in ("levels", "random")]
    assert [k["accel_mps2"] for k in others] == [1.2, 1.2]


@pytest.mark.parametrize(
    ("speeds", "accel", "message"),
    [((0.8, 0.8), 1.0, "slowest < fastest"), ((0.2, 1.0), 1.5, "acceleration")],
)
def test_a_bad_envelope_is_refused(speeds, accel, message):
    with pytest.raises(ValueError, match=message):
        grid.Envelope(*speeds, accel)


def test_a_cell_passes_only_on_every_criterion():
    assert grid.judge(_evaluation()) == []
    cases = [
        ({"fell": 1.0}, "no fall"),
        ({"cost_of_transport": 0.61}, "cost of transport"),
        ({"recovery_ratio": 0.39}, "recovery ratio >= nominal"),
        ({"recovery_ratio_cavagna": 0.29}, "Cavagna's"),
        ({"speed_error_rms_mps": 0.31}, "speed error"),
    ]
    for change, criterion in cases:
        missed = grid.judge(_evaluation(change))
        assert len(missed) == 1 and criterion in missed[0], (change, missed)
    # The distance is judged on every seed, not on the mean.
    missed = grid.judge(_evaluation(policy_distances=(0.94, 1.06)))
    assert missed == [grid.CRITERIA[5]]
    # A metric only the policy lacks misses; one the nominal lacks is not compared.
    assert grid.judge(_evaluation({"recovery_ratio": float("nan")})) == [grid.CRITERIA[2]]


def test_the_table_and_the_csv_carry_every_cell(tmp_path):
    envelope = grid.Envelope(0.2, 1.4, 1.2)
    cells = grid.grid_cells(envelope)
    evaluations = [_evaluation() for _ in cells[:-1]] + [_evaluation({"cost_of_transport": 0.9})]
    grid.write_grid(tmp_path, cells, evaluations, envelope)
    text = (tmp_path / "grid.md").read_text()
    assert "8 of 9 cells pass every criterion" in text
    assert text.count("| pass |") == 8 and "misses: cost of transport" in text
    assert "| 0.5 / 1 |" in text and "0.2-1.4" not in text and "0.20-1.40 m/s" in text
    rows = (tmp_path / "grid.csv").read_text().splitlines()
    assert rows[0].startswith("cell,speed_profile,speed_mps,accel_mps2,controller,seed,fell")
    assert len(rows) == 1 + 9 * 2 * 2
