"""``rockbounce report`` on real campaign files and the shipped model."""

from pathlib import Path

import pytest

from rockbounce.api.query import default_model_path, resolve_model
from rockbounce.cli import main as cli
from rockbounce.dataset import Store
from rockbounce.report import build_report
from rockbounce.runner import level_settings
from rockbounce.sampler import latin_hypercube, narrow_space
from rockbounce.space import EMBANKMENT_DOMAIN
from rockbounce.surrogate.training import read_campaigns
from rockbounce.surrogate.validation import metrics

DATA = Path(__file__).resolve().parents[1] / "data"
HOLDOUT = DATA / "campaign_holdout_seed4.nc"


def test_the_report_charts_a_campaign_and_scores_the_model_on_its_held_out_runs(tmp_path):
    page = build_report(tmp_path, campaigns=[HOLDOUT], holdouts=[HOLDOUT])
    for figure in ("campaigns.png", "holdout.png", "response.png", "sensitivity.png"):
        assert (tmp_path / figure).stat().st_size > 10_000, figure
        assert f"]({figure})" in page.read_text()
    text = page.read_text()
    X, Y, _ = read_campaigns([HOLDOUT])
    model = resolve_model(default_model_path())
    median, std, intervals = model.predict_with_intervals(X, ["Rn"], (0.68, 0.95, 0.99), interval_names=["Rn"])["Rn"]
    scores = metrics(Y["Rn"], median, std, intervals)
    assert f"| Rn | {scores['rmse']:.3g} | {scores['q2']:.3g} |" in text
    runs = len(Store.open(DATA / "campaign_holdout_seed4.h5"))
    assert f"| {HOLDOUT.name} | {runs} |" in text


def test_the_report_charts_an_embankment_campaign_without_a_model(tmp_path, monkeypatch):
    space = narrow_space(None, None, EMBANKMENT_DOMAIN)
    store = tmp_path / "facing.h5"
    Store.create(
        store,
        latin_hypercube(8, space, 1),
        seed=1,
        space=space,
        parameters=tuple(space),
        settings={"fidelity": "lean", "fidelity_settings": level_settings("lean")},
    )
    monkeypatch.setattr("rockbounce.api.query.default_model_path", lambda: tmp_path / "none.nc")
    page = build_report(tmp_path / "out", campaigns=[store])
    assert (tmp_path / "out" / "campaigns.png").exists()
    assert "| facing.h5 | 8 | 8 |" in page.read_text() and "## Model" not in page.read_text()


@pytest.mark.parametrize("flag, value", [("--data", "data"), ("--results", "benchmarks/results")])
def test_the_benchmark_reports_flags_say_what_replaced_them(tmp_path, capsys, flag, value):
    assert cli(["report", "--out", str(tmp_path), flag, value]) != 0
    assert flag in capsys.readouterr().err
