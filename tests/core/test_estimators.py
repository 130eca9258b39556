"""model §5 estimators and the learned model."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import model_differences
from pacs import LearnedModel, learn_model, load_scenario, make_estimator
from pacs.core.estimators import ESTIMATORS, ModelError
from pacs.gate.features import FEATURES, NodeFeatures, load_model
from pacs.gate.learning import simulate_cases


def _features(n: int = 50) -> NodeFeatures:
    rng = np.random.default_rng(0)
    return NodeFeatures(*(rng.uniform(0, 1.5, n) for _ in range(4)))


def test_registry() -> None:
    assert set(ESTIMATORS) == {"exhaustive", "optimistic", "learned"}
    assert not make_estimator("exhaustive").prunes
    assert make_estimator("optimistic").prunes
    np.testing.assert_array_equal(make_estimator("optimistic").ratio(_features()), 1.0)
    with pytest.raises(ValueError):
        make_estimator("nope")


def test_learned_predictions_are_clipped_ratios() -> None:
    est = make_estimator("learned")
    wild = est.ratio(_features(500))  # far outside the training data: clipped
    assert np.all((wild >= 0) & (wild <= 1))
    cases = simulate_cases(load_scenario("miura-shirai"), 2000, np.random.default_rng(5))
    rho = est.ratio(NodeFeatures(*cases.x.T))
    assert np.all((rho >= 0) & (rho <= 1))
    assert len(np.unique(rho)) > 20
    # Better than a constant on fresh cases, too.
    mae = np.mean(np.abs(rho - cases.rho))
    assert mae < np.mean(np.abs(np.mean(cases.rho) - cases.rho))


def test_shipped_model_is_reproduced_by_its_command() -> None:
    shipped = load_model()
    tr = shipped.meta["training"]
    assert tr["command"].startswith("pacs learn")
    again = learn_model(load_scenario(tr["scenario"]), n_cases=tr["cases"], seed=tr["seed"])
    assert again.terms == shipped.terms
    # Floats to helpers.FIT_RTOL (least squares differs in the last bits between
    # machines), held-out errors (rounded to 6 decimals) to one unit of the rounding,
    # every other field of the file exactly.
    assert model_differences(json.loads(again.to_json()), json.loads(shipped.to_json())) == []


def test_model_beats_constant_on_held_out_cases() -> None:
    ho = load_model().meta["held_out"]
    assert ho["model"]["mae"] < ho["constant_mean"]["mae"]
    assert ho["model"]["mae"] < ho["optimistic"]["mae"]


def test_model_json_round_trip_and_errors(tmp_path) -> None:
    m = load_model()
    path = tmp_path / "m.json"
    path.write_text(m.to_json())
    again = load_model(path)
    assert again == m
    doc = json.loads(m.to_json())
    doc["features"] = doc["features"][:2]
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelError, match="features must be"):
        load_model(path)
    path.write_text("{")
    with pytest.raises(ModelError, match="not JSON"):
        load_model(path)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(coefficients=[float("nan")] * len(d["terms"])), "finite numbers"),
        (lambda d: d.update(coefficients=[1e308] * len(d["terms"])), "finite numbers"),
        (lambda d: d.update(coefficients=[True] * len(d["terms"])), "finite numbers"),
        (lambda d: d.update(terms=[[0.5]] * len(d["terms"])), "feature indices"),
        (lambda d: d.update(terms=[[0] * 20] * len(d["terms"])), "at most"),
        (lambda d: d.update(terms=[[]] * 5000, coefficients=[0.0] * 5000), "at most"),
        (lambda d: d.update(terms={"a": 1}), "lists"),
        (lambda d: d.update(terms=[[9]] * len(d["terms"])), "do not match"),
    ],
)
def test_model_values_are_checked(tmp_path, edit, message: str) -> None:
    doc = json.loads(load_model().to_json())
    edit(doc)
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))  # json.dumps writes NaN as the literal NaN
    with pytest.raises(ModelError, match=message) as info:
        load_model(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("content", "message"),
    [(b"[" * 100_000, "nested too deeply"), (b" " * (2 << 20), "larger than"), (b"\xff", "UTF-8")],
)
def test_model_files_are_bounded(tmp_path, content: bytes, message: str) -> None:
    path = tmp_path / "m.json"
    path.write_bytes(content)
    with pytest.raises(ModelError, match=message):
        load_model(path)
    with pytest.raises(ModelError, match="larger than"):
        load_model("/dev/zero")


def test_predictions_stay_finite() -> None:
    m = LearnedModel(((), (2, 2, 2)), (0.5, 1e6), {}, FEATURES)
    x = np.array([[0.5, 0.5, 1e120, 0.5], [0.5, 0.5, np.nan, 0.5], [0.1, 0.2, 0.3, 0.4]])
    rho = m.predict(x)
    assert np.all(np.isfinite(rho)) and np.all((rho >= 0) & (rho <= 1))


@pytest.mark.parametrize("planner", [{"reobserve_ratio": 1e-300}, {"grid_spacing": 1e6}, {}])
def test_learn_stops_when_no_situation_has_open_nodes(planner) -> None:
    s = load_scenario("miura-shirai")
    s = s.replace(planner=planner) if planner else s.replace(sensor={"error_coefficient": 0.0})
    with pytest.raises(ModelError, match="gave no open node") as info:
        learn_model(s, n_cases=200, seed=0)
    assert "\n" not in str(info.value)
