"""Campaigns: the same seeds give the same numbers on any number of workers."""

from __future__ import annotations

import numpy as np
import pytest

from spacepeg.campaign import plot_campaign, run_campaign
from spacepeg.errors import ConfigurationError


@pytest.fixture(scope="module")
def serial():
    return run_campaign([3, 4], experiments=(2,), workers=1, progress=False)


@pytest.mark.slow
def test_workers_do_not_change_the_numbers(serial):
    parallel = run_campaign([3, 4], experiments=(2,), workers=2, progress=False)
    # as_json: NaN (no search phase) becomes None, which compares equal
    assert [r.metrics.as_json() for r in serial.runs] == [
        r.metrics.as_json() for r in parallel.runs
    ]
    assert [r.hole_offset for r in serial.runs] == [r.hole_offset for r in parallel.runs]


@pytest.mark.slow
def test_summary_is_the_statistics_of_the_runs(serial):
    values = serial.values("2", "peak_base_force")
    stats = serial.summary()["2"]["peak_base_force"]
    assert stats["mean"] == pytest.approx(values.mean())
    assert stats["std"] == pytest.approx(values.std(ddof=1))
    assert stats["n"] == 2
    assert "| 2 |" in serial.markdown()


@pytest.mark.slow
def test_plot_is_written(serial, tmp_path):
    path = plot_campaign(serial, tmp_path / "c.png")
    assert path.stat().st_size > 5000


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"seeds": []}, "non-empty"), ({"seeds": [-1]}, "seeds"), ({"experiments": (5,)}, "unknown"),
     ({"workers": 0}, "workers")],
)  # fmt: skip
def test_bad_input(kwargs, match):
    with pytest.raises(ConfigurationError, match=match):
        run_campaign(**{"progress": False, **kwargs})


@pytest.mark.slow
def test_values_are_finite_where_defined(serial):
    assert np.all(np.isfinite(serial.values("2", "peak_contact_force")))


def test_markdown_has_units_medians_and_no_spread_from_one_run():
    from spacepeg.campaign import CampaignResult, CampaignRun
    from spacepeg.experiments import ExperimentMetrics, metric_header

    def metrics(peak, found):
        return ExperimentMetrics(peak, np.nan, 2.0 * peak, np.nan, found, True)

    runs = tuple(
        CampaignRun("2", seed, (0.0, 0.0), metrics(peak, found))
        for seed, (peak, found) in enumerate([(10.0, 1.0), (20.0, np.nan), (60.0, np.nan)])
    )
    result = CampaignResult(runs, optimum=None)  # type: ignore[arg-type]
    stats = result.summary()["2"]
    assert stats["peak_contact_force"]["median"] == 20.0
    table = result.markdown()
    assert metric_header("peak_contact_force") in table and "[N]" in table and "[s]" in table
    row = table.splitlines()[2].split("|")
    assert row[2].strip() == f"30.00 ± {np.std([10, 20, 60], ddof=1):.2f} (20.00)"
    assert "1.00 (n = 1)" in table and "± 0.00" not in table and "n/a" in table
