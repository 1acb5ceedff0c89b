"""The documentation builds with warnings as errors, and every gallery example runs.

One Sphinx build, shared by the tests of this module: it is the slowest test of the suite
(it executes the whole gallery), so it runs once. It builds a copy of ``docs/`` (with the
files its pages include: ``examples/`` and ``benchmarks/results/``) in a temporary folder,
because sphinx-gallery and autosummary write generated pages beside their sources: built in
place, they would land in the source tree and a later build would silently reuse them.
"""

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "docs" / "_ext"))
from skgp_docs import case_study_record  # noqa: E402

CASE_STUDY = "plot_hydraulic_actuator_case_study"
# Found where the example looks for it (beside the repository, or $SKGP_EHSI_DATA); the
# copied build is told where, since the copy has no shared/ above it.
RECORD = case_study_record()
EXAMPLES = sorted(p for p in (REPO / "docs" / "examples").glob("plot_*.py")
                  if RECORD is not None or p.stem != CASE_STUDY)
GENERATED = ("_build", "auto_examples", "gen_modules")
# The build executes the gallery; on a loaded two-core machine it takes a few minutes.
TIMEOUT_SECONDS = 900


def _copy_sources(root: Path) -> Path:
    ignore = shutil.ignore_patterns(*GENERATED, "__pycache__")
    shutil.copytree(REPO / "docs", root / "docs", ignore=ignore)
    shutil.copytree(REPO / "examples", root / "examples", ignore=ignore)
    shutil.copytree(REPO / "benchmarks" / "results", root / "benchmarks" / "results")
    return root / "docs"


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    """Run the HTML build once; return (html folder, gallery folder, output log, start time)."""
    out = tmp_path_factory.mktemp("docs")
    docs = _copy_sources(out / "source")
    started = time.time()
    env = {**os.environ, "MPLBACKEND": "Agg"}
    if RECORD is not None:
        env["SKGP_EHSI_DATA"] = str(RECORD.parents[1])
    command = [
        sys.executable, "-m", "sphinx",
        "-W", "--keep-going",
        "-b", "html",
        "-d", str(out / "doctrees"),
        # sphinx-gallery skips examples it ran before unless told otherwise, and a skipped
        # example proves nothing about the current code.
        "-D", "sphinx_gallery_conf.run_stale_examples=True",
        str(docs), str(out / "html"),
    ]
    completed = subprocess.run(
        command, capture_output=True, text=True, env=env, timeout=TIMEOUT_SECONDS, check=False
    )
    log = completed.stdout + completed.stderr
    assert completed.returncode == 0, f"the docs build failed:\n{log[-6000:]}"
    return out / "html", docs / "auto_examples", log, started


def test_gallery_is_not_empty():
    assert len(EXAMPLES) >= 8, [p.name for p in EXAMPLES]


def test_docs_build_without_warnings(build):
    html, _, log, _ = build
    assert (html / "index.html").is_file()
    for page in ("getting_started", "user_guide/gp_concepts", "user_guide/identification",
                 "paper_experiment", "api", "benchmarks", "auto_examples/index"):
        assert (html / f"{page}.html").is_file(), page
    executed = re.search(r"successfully executed (\d+) out of (\d+) file", log)
    assert executed is not None, log[-3000:]
    assert executed.group(1) == executed.group(2) == str(len(EXAMPLES)), executed.group(0)


@pytest.mark.parametrize("example", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_produced_output(build, example):
    html, gallery, _, started = build
    page = html / "auto_examples" / f"{example.stem}.html"
    assert page.is_file()
    text = page.read_text(encoding="utf-8")
    assert "Traceback (most recent call last)" not in text
    # Every example draws at least one figure; a fresh one shows that it ran in this build.
    figures = sorted((gallery / "images").glob(f"sphx_glr_{example.stem}_[0-9][0-9][0-9].png"))
    assert figures, f"{example.name} made no figure"
    assert all(f.stat().st_mtime >= started - 1 for f in figures), "stale figures"
    assert all(f.stat().st_size > 1000 for f in figures)


def test_the_build_writes_nothing_into_the_source_tree(build):
    *_, started = build
    for name in GENERATED:
        folder = REPO / "docs" / name
        fresh = [p for p in folder.rglob("*") if p.stat().st_mtime >= started - 1]
        assert not fresh, fresh[:3]


def test_without_its_record_the_case_study_says_what_is_missing(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "SKGP_EHSI_DATA"}
    completed = subprocess.run(
        [sys.executable, str(REPO / "docs" / "examples" / f"{CASE_STUDY}.py")],
        cwd=tmp_path, env={**env, "MPLBACKEND": "Agg"}, capture_output=True, text=True,
        timeout=120, check=False)
    assert completed.returncode == 1
    message = completed.stderr.strip().splitlines()[-1]
    assert "hydraulic_actuator/hydraulic_actuator.csv" in message
    assert "DaISy" in message and "SKGP_EHSI_DATA" in message
    assert "Traceback" not in completed.stderr


def test_without_its_record_the_build_leaves_the_case_study_out(monkeypatch):
    import skgp_docs

    monkeypatch.setattr(skgp_docs, "case_study_record", lambda: None)
    settings = {"__file__": str(REPO / "docs" / "conf.py")}
    exec(compile((REPO / "docs" / "conf.py").read_text(), "conf.py", "exec"), settings)
    pattern = settings["sphinx_gallery_conf"]["ignore_pattern"]
    assert re.search(pattern, f"/docs/examples/{CASE_STUDY}.py")
    assert not re.search(pattern, "/docs/examples/plot_free_run_validation.py")


def test_the_identifier_page_lists_every_method_of_its_mixin():
    # autodoc leaves inherited methods out; the class template names the mixin's one by one.
    from skgp_ehsi._identification.linear import LinearModelsMixin

    template = (REPO / "docs" / "_templates" / "autosummary" / "class.rst").read_text()
    listed = set(re.findall(r"\.\. automethod:: (\w+)", template))
    public = {name for name in vars(LinearModelsMixin)
              if not name.startswith("_") and callable(getattr(LinearModelsMixin, name))}
    assert listed == public
