"""The figures: built without pyplot (no backend chosen by importing them), written atomically."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from matplotlib.figure import Figure


def test_importing_the_plot_modules_chooses_no_backend():
    code = ("import sys, qreason.plots.learning, qreason.plots.model, qreason.plots.plans, qreason.plots.bench, "
            "qreason.plots.bound, qreason.plots.trajectory, qreason.runfolder, qreason.cli.explain\n"
            "print('matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"  # no pyplot: nothing switched the session's backend


def test_figure_functions_return_figures_and_plot_functions_write_files(tmp_path):
    from qreason.plots.learning import learning_curve_figure, plot_learning_curve
    from qreason.plots.trajectory import trajectory_figure

    fig = learning_curve_figure([-6.0, -5.0, -1.5], [False, False, True], experimentation_episodes=2)
    assert isinstance(fig, Figure) and fig.axes[0].get_xlabel() == "episode"
    t = np.arange(4) * 0.02
    fig = trajectory_figure(t, np.zeros(4), np.zeros(4), np.zeros(3))
    assert [ax.get_ylabel() for ax in fig.axes] == ["theta [deg]", "theta_dot [deg/s]", "F [N]"]
    path = plot_learning_curve([-1.0, -2.0], [True, False], tmp_path / "curve.png")
    assert path.stat().st_size > 1000 and not list(tmp_path.glob(".curve*"))


def test_the_episode_figure_has_units_and_the_reference_beside_it(tmp_path):
    from qreason.domains import get_task
    from qreason.plots.episode import episode_figure
    from qreason.reference import load_reference, task_reference

    task = get_task("cartpole")
    ref = task_reference(task)
    assert ref is not None and ref.label == "optimal-control bound" and abs(ref.reward - (-1.3958)) < 1e-3
    assert len(ref.variables["theta"]) == 301 and len(ref.controls["F"]) == 300
    assert get_task("cartpole", {"pole_length_m": 2.0}).reference is None  # computed for the described plant only
    obs = np.column_stack([np.linspace(-np.pi, np.pi, 301), np.zeros(301)])
    fig = episode_figure(obs, np.full((300, 1), 100.0), task.domain, reference=ref, reward=-1.5,
                         wrapped=task.measure_wrapped)
    assert [ax.get_ylabel() for ax in fig.axes] == ["theta [deg]", "theta_dot [deg/s]", "F [N]"]
    assert fig.axes[-1].get_xlabel() == "time [s]"
    assert len(fig.axes[0].lines) == 2 and len(fig.axes[2].lines) == 2  # learned and reference
    assert max(np.nanmax(np.abs(line.get_ydata())) for line in fig.axes[0].lines) <= 180.0 + 1e-9  # degrees
    # a reference file from someone else: checked, one line
    bad = tmp_path / "bad.json"
    for text, message in (("{", "not JSON"), ('{"dt_s": 0.02, "variables": {"theta": [1, "x"]}}', "numbers"),
                          ('{"dt_s": -1, "variables": {}}', "dt_s"),
                          ('{"dt_s": 0.02, "variables": {"a": [1, 2]}, "controls": {"F": [1, 2]}}', "one fewer")):
        bad.write_text(text)
        try:
            load_reference(bad)
        except Exception as exc:  # noqa: BLE001
            assert message in str(exc) and "\n" not in str(exc), (text, str(exc))
        else:
            raise AssertionError(text)


def test_train_draws_the_last_episode_against_time(tmp_path):
    from qreason.cli import main

    out = tmp_path / "run"
    assert main(["train", "--episodes", "4", "--out", str(out), "--no-progress"]) == 0
    assert (out / "episode_last.png").stat().st_size > 10_000 and (out / "episode_strip.png").is_file()
    assert main(["explain", str(out)]) == 0
    assert (out / "explain_episode.png").stat().st_size > 10_000
