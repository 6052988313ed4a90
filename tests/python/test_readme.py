"""The README's notebook example runs as printed, after the README's
first example's `simulate` and `ingest`, and draws what it says."""

import re

import matplotlib

matplotlib.use("Agg")  # no display here; the lab's notebook has its own

import matplotlib.pyplot as plt  # noqa: E402

from conftest import ROOT, exo  # noqa: E402


def test_the_readme_s_notebook_example_reads_scores_and_draws_a_trial(tmp_path, monkeypatch):
    readme = (ROOT / "README.md").read_text()
    (example,) = re.findall(r"```python\n(.*?)```", readme, re.S)
    monkeypatch.chdir(tmp_path)
    exo("simulate", "--subjects", "2", "--out", "outputs/sim")
    exo("ingest", "outputs/sim", "--out", "outputs/std")
    plt.close("all")
    scope = {}
    exec(compile(example, "README.md", "exec"), scope)
    acc, phase = scope["acc"], scope["phase"]
    # pi_phase_accuracy of every run (20), and the trial's φ and φ̂ drawn.
    assert acc["run"].n_unique() == 20 and acc["value"].is_finite().all()
    lines = plt.gca().get_lines()
    assert [l.get_label() for l in lines] == ["φ (insoles)", "φ̂"]
    assert all(len(l.get_xdata()) == phase.height > 1000 for l in lines)
    plt.savefig(tmp_path / "figure.png")
    assert (tmp_path / "figure.png").stat().st_size > 10_000
