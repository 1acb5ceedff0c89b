"""OutputFolder: a target checked before the fit and filled only with complete results."""

import os

import pytest

from skgp_ehsi.experiment._output_folder import OutputFolder


def staged_with(folder, **files):
    staged = folder.stage()
    for name, text in files.items():
        (staged / name).write_text(text)
    return staged


def test_a_target_that_is_a_file_is_refused_by_its_option(tmp_path):
    (tmp_path / "out").write_text("x")
    with pytest.raises(ValueError, match=r"--results .*out is a file, not a folder"):
        OutputFolder(tmp_path / "out", option="--results").check(["a.csv"])


def test_a_result_name_taken_by_a_folder_is_refused(tmp_path):
    (tmp_path / "out" / "metrics.csv").mkdir(parents=True)
    with pytest.raises(ValueError, match=r"holds 'metrics\.csv', which is not a file"):
        OutputFolder(tmp_path / "out").check(["results.json", "metrics.csv"])


def test_a_target_under_a_file_cannot_be_written(tmp_path):
    (tmp_path / "plain").write_text("x")
    with pytest.raises(ValueError, match=r"--output .*plain/out: cannot write in .*plain"):
        OutputFolder(tmp_path / "plain" / "out").check([])


def test_check_makes_the_missing_parents_but_not_the_target_and_leaves_no_probe(tmp_path):
    folder = OutputFolder(tmp_path / "a" / "b" / "out")
    folder.check(["results.json"])
    assert (tmp_path / "a" / "b").is_dir() and not (tmp_path / "a" / "b" / "out").exists()
    assert list((tmp_path / "a" / "b").iterdir()) == []


def test_an_existing_target_passes_the_check_unchanged(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "metrics.csv").write_text("old")
    OutputFolder(tmp_path / "out").check(["metrics.csv"])
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["metrics.csv"]


def test_results_are_staged_inside_an_existing_target_and_beside_a_missing_one(tmp_path):
    (tmp_path / "there").mkdir()
    inside = OutputFolder(tmp_path / "there").stage()
    beside = OutputFolder(tmp_path / "missing").stage()
    assert inside.parent == tmp_path / "there" and beside.parent == tmp_path
    assert inside.name.startswith(".") and beside.name.startswith(".")
    assert list(inside.iterdir()) == [] and list(beside.iterdir()) == []
    assert inside != OutputFolder(tmp_path / "there").stage()


def test_publishing_to_a_missing_target_moves_the_staged_folder_in(tmp_path):
    folder = OutputFolder(tmp_path / "out")
    staged = staged_with(folder, **{"results.json": "{}"})
    umask = os.umask(0o027)
    try:
        folder.publish(staged, ["results.json", "metrics.csv"])
    finally:
        os.umask(umask)
    assert not staged.exists()
    assert (tmp_path / "out" / "results.json").read_text() == "{}"
    assert os.stat(tmp_path / "out").st_mode & 0o777 == 0o750


def test_publishing_replaces_owned_results_and_keeps_the_users_files(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    for name, text in {"results.json": "old", "free_run.png": "old figure",
                       "notes.txt": "mine"}.items():
        (target / name).write_text(text)
    folder = OutputFolder(target)
    staged = staged_with(folder, **{"results.json": "new", "metrics.csv": "new table"})
    folder.publish(staged, ["results.json", "metrics.csv", "free_run.png"])
    assert sorted(p.name for p in target.iterdir()) == ["metrics.csv", "notes.txt",
                                                        "results.json"]
    assert (target / "results.json").read_text() == "new"
    assert (target / "notes.txt").read_text() == "mine"


def test_results_go_where_a_link_points(tmp_path):
    (tmp_path / "real").mkdir()
    os.symlink(tmp_path / "real", tmp_path / "link")
    folder = OutputFolder(tmp_path / "link")
    folder.check(["results.json"])
    staged = staged_with(folder, **{"results.json": "{}"})
    assert staged.parent == tmp_path / "real"
    folder.publish(staged, ["results.json"])
    assert (tmp_path / "link").is_symlink()
    assert [p.name for p in (tmp_path / "real").iterdir()] == ["results.json"]


def test_discard_removes_a_staged_folder_and_what_it_holds(tmp_path):
    folder = OutputFolder(tmp_path / "out")
    staged = staged_with(folder, **{"metrics.csv": "half"})
    folder.discard(staged)
    assert list(tmp_path.iterdir()) == []
    OutputFolder.discard(staged)  # already gone: nothing to do
