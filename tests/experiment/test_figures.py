"""The main job's figures: four PNG files, their axes labelled with the user's names."""

import dataclasses

import pytest

from skgp_ehsi.experiment._figures import FIGURE_NAMES, write_figures

matplotlib = pytest.importorskip(
    "matplotlib", reason="the figures need matplotlib, the optional plot extra; the test "
    "extra installs it, so CI runs these")
matplotlib.use("Agg")

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def labels(monkeypatch):
    """The y labels and titles of every figure drawn, by file name (nothing is rendered)."""
    from matplotlib.figure import Figure

    seen = {}

    def record(figure, path, *args, **kwargs):
        seen[path.name] = ([ax.get_ylabel() for ax in figure.axes],
                           [ax.get_title() for ax in figure.axes])

    monkeypatch.setattr(Figure, "savefig", record)
    return seen


def shown(texts):
    return {text for text in texts if text}


def test_the_four_figures_are_written_as_png_and_closed(tiny_experiment, tmp_path):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    written = write_figures(tiny_experiment, tmp_path)
    assert written == [tmp_path / name for name in FIGURE_NAMES]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(FIGURE_NAMES)
    for path in written:
        assert path.read_bytes()[:8] == PNG
    assert plt.get_fignums() == before


def test_the_free_run_panels_name_each_record_and_its_role(tiny_experiment, tmp_path, labels):
    write_figures(tiny_experiment, tmp_path)
    ylabels, titles = labels["free_run.png"]
    assert [t for t in titles if t] == ["train (training), free run",
                                        "validation_1 (validation), free run",
                                        "validation_2 (validation), free run"]
    assert shown(ylabels) == {"position [rad]"}
    assert shown(labels["commands.png"][0]) == {"x3 [V]"}
    assert "lowest final error of 1 runs" in labels["fitness_history.png"][1][0]


@pytest.mark.parametrize(("unit", "command_unit", "output_label", "command_label"), [
    (None, None, "angle", "valve"), ("mm", "mA", "angle [mm]", "valve [mA]")])
def test_the_axes_show_the_users_names_and_units(tiny_experiment, tmp_path, labels, unit,
                                                 command_unit, output_label, command_label):
    named = dataclasses.replace(tiny_experiment, variable_names=("angle", "rate", "valve"))
    write_figures(named, tmp_path, quantity="angle", unit=unit, command_unit=command_unit)
    assert shown(labels["free_run.png"][0]) == {output_label}
    assert shown(labels["commands.png"][0]) == {command_label}
