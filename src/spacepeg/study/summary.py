"""The results page's words around its tables: the summary at the top, the base force beside
Table 3 and what is reproducible (`pages.results_markdown` places them)."""

from __future__ import annotations

import json
from pathlib import Path

from .. import paper
from .report import READING_LABEL, StudyReport, _cell
from .run_info import STUDY_PACKAGES

# ------------------------------------------------------------------ the page's words
_VERDICT_WORDS = (
    ("reproduces", "reproduce{s}"),
    ("same direction, smaller", "hold{s} in direction but smaller than the paper's figure"),
    ("not shown", "{is} not shown (the interval holds 0)"),
    ("contradicted", "{is} contradicted"),
)


def summary_markdown(reports: dict[str, StudyReport], folder: Path) -> str:
    """The page's opening summary in words, from the claims' verdicts under each reading and
    Table 3 of DIR/reproduce.json (when present): which claims reproduce, under which
    reading, with the main numbers."""
    lines = []
    for reading, report in reports.items():
        claims = report.claims
        parts = []
        for verdict, words in _VERDICT_WORDS:
            these = [c for c in claims if c.verdict == verdict]
            if not these:
                continue
            one = len(these) == 1
            said = words.format(s="s" if one else "", **{"is": "is" if one else "are"})
            named = "".join(f"\n    - {c.claim}: {c.ours}" for c in these)
            parts.append(f"\n  - {len(these)} {said}:{named}")
        lines.append(
            f"- **Under {READING_LABEL[reading]}**, of the {len(claims)} claims" + "".join(parts)
        )
    path = folder / "reproduce.json"
    if path.is_file():
        doc = json.loads(path.read_text())
        t = doc["table3"]
        ours = ", ".join(_cell(t[k]["transition_base_force"]) for k in ("1", "2", "3"))
        theirs = ", ".join(f"{t[k]['paper_transition_base_force']:.0f}" for k in ("1", "2", "3"))
        # the seeds' figures are of the window (`window_reading`): the scenario's too
        one = doc["experiments"]["1"]
        peak1 = one.get("transition_window_peak", t["1"]["transition_peak"])
        impact = ""
        if "transition_window_peak" in one:
            impact = (
                f"; its first impact, the paper's event, {_cell(one['transition_peak'])} N"
                f" on the {one['transition_event']}"
            )
        side = (
            "above the 100 N range as the paper says"
            if peak1 > paper.SENSOR_RANGE
            else ("below the 100 N range")
        )
        seeded = "; ".join(
            f"{r}: {reports[r].claims[0].ours}" for r in reports if reports[r].claims
        )
        lines.append(
            f"- **Experiment 1's contact peak** in the transition window is {_cell(peak1)} N in"
            f" the paper's scenario (the paper: {t['1']['paper_transition_peak']:.0f} N{impact}),"
            f" {side}, but over the seeded hole offsets its mean is below the range"
            f" ({seeded}). Both are measured: the scenario is one hole offset, the seeds are"
            " the whole ±5 mm square, and how hard the peg meets the hole's edge depends on"
            " where the hole is. The claim holds for that offset, not as a rule."
        )
        lines.append(
            f"- **The base force** in orbit is {ours} N in the paper's scenario against the"
            f" paper's {theirs} N: the paper's figures fit the weight of arm, peg and base plus"
            " the contact force (next to Table 3 below), which an arm in orbit does not carry."
        )
    lines.append(
        "- **Reproducibility**: these numbers are bit-exact on one machine for any number of"
        " workers, and agree to about 1e-8 relative across machines (the last section)."
    )
    return "\n".join(lines)


def reproducibility_markdown(run: dict | None) -> str:
    """What is bit-exact and what holds across machines, with the versions the rows came
    from (study-run.json's "versions")."""
    versions = (run or {}).get("versions") or {}
    pinned = ", ".join(f"{k} {v}" for k, v in versions.items() if k in STUDY_PACKAGES)
    env = (
        f" They were computed with Python {versions.get('python')}, {pinned}, BLAS kernel "
        f"{versions.get('blas_kernel')} ({versions.get('versions_note', 'study-run.json')})."
        if versions
        else ""
    )
    return f"""## Reproducibility

- **Bit-exact**: on one machine (the same packages and the same BLAS kernel), a seed gives the
  same numbers in one process, on any number of dask workers, local or remote, and after a
  resumed run (`tests/test_campaign.py`); a Gymnasium episode is the same for the same seed
  and actions.
- **Across machines**: OpenBLAS picks a kernel for the CPU (`OPENBLAS_CORETYPE` names it), and
  each kernel rounds differently. Rerun under seven kernels, the seeded sample of committed
  rows that `tests/test_study.py` checks drifts by 7.4e-9 relative at most, and the compiled
  and reference paths by up to 2e-6 of the base wrench's scale at contact onsets
  (`benchmarks/kernel_spread.py`); the tests hold each comparison to about ten times its
  measured drift, under the machine's kernel and under Prescott (`.ci/run`). Some rows are
  more sensitive: over 150 random committed rows rerun on one machine, 144 reproduce to 1e-7
  and 6 (4 %, whole-run and window peaks decided at a contact event) differ by up to 1.4e-5
  relative, and such a row moves by up to 2e-5 between kernels; far below the study's
  intervals. Long contact-rich runs with the plate fixed in the world and a free bus
  are chaotic (a 1e-15 rad change in q0 parts two runs after 0.3 s of search): there only the
  window before that is compared.
- **The same versions**: `pip install -e . -c constraints/study.txt` installs the versions
  these rows were verified under.{env}
"""


def base_force_paragraph(doc: dict) -> str:
    """Why the paper's base forces are hundreds of newtons and ours tens, next to Table 3 (the
    measurement is in paper-deviations.md, "The paper's base force and gravity")."""
    t = doc["table3"]
    from ..model import STANDARD_GRAVITY, Arm

    # arm + peg + base link under the toolbox's 1 g [N]
    weight = (Arm.paper().total_mass + paper.BASE_MASS) * abs(STANDARD_GRAVITY[2])
    gaps = ", ".join(
        f"{t[k]['paper_transition_base_force'] - t[k]['paper_transition_peak']:.0f}"
        for k in ("1", "2", "3")
    )
    return (
        "**The base force.** Ours is the arm's force on its base in orbit: the contact force"
        " passed on through the arm's inertia, tens of newtons. The paper's base forces exceed"
        f" its contact peaks by {gaps} N (experiments 1, 2, 3); for experiments 2 and 3 that is"
        f" within 1.5 % of the weight of arm, peg and base link under 1 g, {weight:.1f} N: what"
        " a Robotics-Toolbox `rne` with its default gravity returns when it is handed the"
        " sensed contact wrench as `fext` (read as the load on the environment, so the two add"
        "). Experiment 1's 1086 N is not explained by it. Run under 1 g"
        " (`run_experiment(n, gravity=True)`), our base force sits at the weight (453-465 N),"
        " but the press unloads the base instead of adding to it: [paper-deviations.md]"
        "(paper-deviations.md#the-papers-base-force-and-gravity)."
    )
