"""Sphinx directives of the skgp_ehsi docs: tables and pages filled from the code at build time.

- ``gp-parameter-table``: GP concepts mapped to GPRegressor parameters, with the defaults and
  the paper's settings read from the package, so the table cannot drift from the code.
- ``cli-help``: the ``skgp-ehsi --help`` text of the installed command line.
- ``benchmark-results``: the Markdown reports in ``benchmarks/results/`` of the repository,
  included as they are when the build runs, or a note saying none were there.

It also tells ``conf.py`` whether the case study's measured record is there
(:func:`case_study_record`).
"""

from __future__ import annotations

import os
from pathlib import Path

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "benchmarks" / "results"


CASE_STUDY_RECORD = Path("hydraulic_actuator") / "hydraulic_actuator.csv"


def case_study_record() -> Path | None:
    """The measured record the case-study example reads, where that example looks for it.

    In the folder ``$SKGP_EHSI_DATA``, or in ``shared/data`` above the documentation's
    repository; None when it is in neither (a clone without the development data).
    """
    places = [Path(os.environ["SKGP_EHSI_DATA"])] if os.environ.get("SKGP_EHSI_DATA") else []
    places += [folder / "shared" / "data" for folder in [REPO, *REPO.parents]]
    for place in places:
        if (place / CASE_STUDY_RECORD).is_file():
            return place / CASE_STUDY_RECORD
    return None


def _literal(value) -> str:
    """A parameter value as inline code; tuples of names read better without quotes."""
    if isinstance(value, tuple | list) and all(isinstance(v, str) for v in value):
        text = ", ".join(value)
    else:
        text = repr(value)
    return f"``{text}``"


class GPParameterTable(SphinxDirective):
    """A list-table of ``concept | parameters | meaning`` rows, completed with the values.

    Each content line is ``concept | param[, param...] | meaning``; the directive appends the
    default of every parameter and its value in ``PAPER_SETTINGS`` (or "as default").
    """

    has_content = True

    def run(self) -> list[nodes.Node]:
        from skgp_ehsi import PAPER_SETTINGS, GPRegressor

        defaults = GPRegressor().get_params(deep=False)
        lines = [
            ".. list-table::",
            "   :header-rows: 1",
            "   :widths: auto",
            "",
            "   * - GP concept",
            "     - parameter",
            "     - what it does",
            "     - default",
            "     - paper",
        ]
        for number, line in enumerate(self.content, start=1):
            parts = [part.strip() for part in line.split("|")]
            if len(parts) != 3:
                raise self.error(f"row {number}: expected 'concept | parameters | meaning'.")
            concept, names, meaning = parts
            params = [name.strip() for name in names.split(",") if name.strip()]
            unknown = [name for name in params if name not in defaults]
            if unknown:
                raise self.error(f"row {number}: GPRegressor has no parameter {unknown}.")
            default = "; ".join(_literal(defaults[name]) for name in params)
            paper = "; ".join(
                _literal(PAPER_SETTINGS[name]) if name in PAPER_SETTINGS else "as default"
                for name in params
            )
            lines += [
                f"   * - {concept}",
                f"     - {', '.join(f'``{name}``' for name in params)}",
                f"     - {meaning}",
                f"     - {default}",
                f"     - {paper}",
            ]
        container = nodes.container()
        self.state.nested_parse(StringList(lines, source="gp-parameter-table"), 0, container)
        return container.children


class CliHelp(SphinxDirective):
    """The help text of ``skgp-ehsi``, as the installed version prints it."""

    def run(self) -> list[nodes.Node]:
        from skgp_ehsi.cli import build_parser

        # argparse wraps to the terminal width; a fixed width keeps the page reproducible.
        previous = os.environ.get("COLUMNS")
        os.environ["COLUMNS"] = "80"
        try:
            text = build_parser().format_help()
        finally:
            if previous is None:
                del os.environ["COLUMNS"]
            else:
                os.environ["COLUMNS"] = previous
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return [block]


class BenchmarkResults(SphinxDirective):
    """Include every ``benchmarks/results/*.md`` report, or say that there is none."""

    def run(self) -> list[nodes.Node]:
        reports = sorted(RESULTS.glob("*.md")) if RESULTS.is_dir() else []
        if not reports:
            note = nodes.note()
            self.state.nested_parse(
                StringList(
                    [
                        "No benchmark reports were found in ``benchmarks/results/`` when these "
                        "pages were built. Run the benchmarks (see ``benchmarks/``) and rebuild "
                        "the docs to include them here."
                    ],
                    source="benchmark-results",
                ),
                0,
                note,
            )
            return [note]
        # Sphinx reads an absolute include path from the source root, so give it relative to
        # this document's folder instead.
        here = Path(self.env.doc2path(self.env.docname)).parent
        lines = []
        for report in reports:
            # A rebuild must notice a new or changed report.
            self.env.note_dependency(str(report))
            relative = Path(os.path.relpath(report, here)).as_posix()
            lines += [f".. include:: {relative}", "   :parser: myst_parser.sphinx_", ""]
        container = nodes.container()
        nested_parse_with_titles(
            self.state, StringList(lines, source="benchmark-results"), container
        )
        return container.children


class GalleryOrder:
    """Sort key of sphinx-gallery: the examples in reading order, any new one at the end.

    sphinx-gallery calls ``GalleryOrder(src_dir)(filename)``; the names are listed here
    rather than numbered in the file names so that the pages keep short, stable addresses.
    """

    ORDER = (
        "plot_free_run_validation.py",
        "plot_pipeline_grid_search.py",
        "plot_time_series_cv.py",
        "plot_custom_function.py",
        "plot_seed_programs.py",
        "plot_simulator_parameters.py",
        "plot_export_c.py",
        "plot_simulation_error_identification.py",
        "plot_hydraulic_actuator_case_study.py",
        "plot_paper_experiment.py",
    )

    def __init__(self, src_dir):
        self.src_dir = src_dir

    def __call__(self, filename):
        name = Path(filename).name
        rank = self.ORDER.index(name) if name in self.ORDER else len(self.ORDER)
        return (rank, name)

    def __repr__(self):
        # sphinx-gallery compares configurations by repr to decide what to rebuild.
        return f"{type(self).__name__}({self.ORDER})"


def skip_metadata_requests(app, what, name, obj, skip, options):
    """Leave out scikit-learn's generated ``set_*_request`` methods.

    scikit-learn adds them to every estimator whose ``fit`` or ``score`` takes
    ``sample_weight``; their docstrings point into scikit-learn's own glossary, which these
    pages do not have, and they are documented there.
    """
    if name.startswith("set_") and name.endswith("_request"):
        return True
    return None


def setup(app):
    """Register the directives and the autodoc filter."""
    app.setup_extension("sphinx.ext.autodoc")  # provides the event connected below
    app.connect("autodoc-skip-member", skip_metadata_requests)
    app.add_directive("gp-parameter-table", GPParameterTable)
    app.add_directive("cli-help", CliHelp)
    app.add_directive("benchmark-results", BenchmarkResults)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
