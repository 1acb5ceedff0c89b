"""report.html: one self-contained page with every figure and table of a main-job run."""

import base64
import json
from html.parser import HTMLParser

import pytest

from skgp_ehsi import cli
from skgp_ehsi.datasets import load_actuator_records

pytest.importorskip("matplotlib", reason="the figures need matplotlib, the optional plot "
                    "extra; the test extra installs it, so CI runs these")


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images, self.links, self.tags, self.text = [], [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        for name in ("href", "src"):
            if name in attrs and tag != "img":
                self.links.append(attrs[name])

    def handle_data(self, data):
        self.text.append(data)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report")
    train = folder / "train.csv"
    load_actuator_records()["train"].iloc[:600].to_csv(train, index=False)
    out = folder / "out"
    assert cli.main(["--population", "40", "--generations", "3", "--runs", "1", "--n-jobs",
                     "1", "--quiet", "--output", str(out), "--train", str(train),
                     "--speed-time-constant", "0.02"]) == 0
    page = _Page()
    page.feed((out / "report.html").read_text(encoding="utf-8"))
    return out, page


def test_the_report_embeds_every_figure_and_needs_no_network(run):
    out, page = run
    figures = sorted(out.glob("*.png"))
    assert len(figures) == 4 and len(page.images) == len(figures)
    for source in page.images:
        prefix = "data:image/png;base64,"
        assert source.startswith(prefix)
        assert base64.b64decode(source[len(prefix):])[:8] == b"\x89PNG\r\n\x1a\n"
    embedded = {base64.b64decode(s.split(",", 1)[1]) for s in page.images}
    assert embedded == {path.read_bytes() for path in figures}
    assert page.links == [] and "script" not in page.tags and "link" not in page.tags


def test_the_report_shows_every_equation_and_table(run):
    out, page = run
    text = "".join(page.text)
    document = json.loads((out / "results.json").read_text())
    for model in document["models"]:
        assert model["equation"] in text
    # Run, errors, candidates, runs, Pareto front, settings, versions.
    assert page.tags.count("table") == 7
    for heading in ("Run", "Errors per record", "How firm the choice is", "Candidates", "GP runs",
                    "Pareto front", "Settings", "Versions"):
        assert heading in text
    assert document["versions"]["numpy"] in text
    # The title names the training record and every record the models were checked on.
    validation = [name for name in document["records"] if name != document["train_record"]]
    title = f"a model identified on {document['train_record']}"
    assert title + (f", checked on {', '.join(validation)}" if validation else "") in text
