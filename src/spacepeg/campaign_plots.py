"""A campaign's figure: box plots of its headline metrics per experiment (PNG, atomic)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .experiments import METRICS as METRIC_VOCABULARY

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["plot_campaign"]


class CampaignRows(Protocol):
    """What the figure reads of a `campaign.CampaignResult` (named structurally, so that this
    module does not import the campaign's, which re-exports it)."""

    @property
    def frame(self) -> pd.DataFrame: ...

    def experiments(self) -> list[str]: ...

    def values(self, experiment: str, metric: str) -> np.ndarray: ...


def plot_campaign(result: CampaignRows, path: str | Path) -> Path:
    """Box plots of a `campaign.CampaignResult`'s sudden change, base force peak and search RMS
    per experiment (PNG, atomic)."""
    from ._io import atomic_savefig, new_figure

    labels = result.experiments()
    fig = new_figure((10, 3.4))
    axes = fig.subplots(1, 3)
    for ax, metric in zip(
        axes, ("sudden_change", "peak_base_force", "force_rms_error_search"), strict=True
    ):
        data = [v[np.isfinite(v)] for v in (result.values(e, metric) for e in labels)]
        ax.boxplot(data, tick_labels=[e.replace("-no-compensation", "\nno comp.") for e in labels])
        label, unit = METRIC_VOCABULARY[metric]
        quantity = {"N": "force", "s": "time", "m": "distance", "deg": "angle"}.get(unit, "")
        ax.set(title=label, ylabel=f"{quantity} [{unit}]".strip(), xlabel="experiment")
        ax.title.set_fontsize(9)
    n = result.frame["seed"].nunique()
    fig.suptitle(f"{n} seeded hole offset{'s' if n != 1 else ''} and model errors")
    return atomic_savefig(fig, path)
