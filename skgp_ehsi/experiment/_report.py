"""The main job's one page: ``report.html``, self-contained (no script, no network).

Everything a person looks at after a run, in one file beside the machine-readable ones: the
equations, the errors per record, how firm the choice of GP 1 is, every figure (PNG files
embedded as data URIs), the search's tables, the settings and the versions.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

import pandas as pd

from ._candidates import stability_sentence
from ._outputs import versions
from ._run import ExperimentResult

__all__ = ["REPORT_NAME", "write_report"]

REPORT_NAME = "report.html"

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 72em; color: #222;
       line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: right; }
th { background: #f2f2f2; } td.text, th.text { text-align: left; }
code.equation { display: block; white-space: pre-wrap; word-break: break-all;
                background: #f7f7f7; padding: 0.5em; margin: 0.3em 0 1em; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #555; }
.scroll { max-height: 28em; overflow: auto; }
"""

_FIGURE_CAPTIONS = {
    "free_run.png": "Free run of every model against the measured output, per record.",
    "fitness_history.png": "Fitness history of the GP run with the lowest final error.",
    "pareto_front.png": "The search's Pareto front and the reported models.",
    "commands.png": "The commands of the records.",
}


def _table(frame: pd.DataFrame, index: bool = False, digits: int = 6) -> str:
    shown = frame.copy()
    for column in shown.columns:
        if pd.api.types.is_float_dtype(shown[column]):
            shown[column] = shown[column].map(lambda v: f"{v:.{digits}g}")
    return shown.to_html(index=index, border=0, escape=True, na_rep="")


def _figure(path: Path) -> str:
    encoded = base64.b64encode(path.read_bytes()).decode("ascii")
    caption = html.escape(_FIGURE_CAPTIONS.get(path.name, path.name))
    return (f'<figure><img alt="{html.escape(path.name)}" '
            f'src="data:image/png;base64,{encoded}"><figcaption>{caption} '
            f"({html.escape(path.name)})</figcaption></figure>")


def _plain(value: Any) -> str:
    """A run-info value as a person writes it: a command as typed, a mapping as its items."""
    if isinstance(value, (list, tuple)):
        return " ".join(str(v) for v in value)
    if isinstance(value, dict):
        return "; ".join(f"{k}: {_plain(v)}" for k, v in value.items())
    return str(value)


def _settings(settings: dict[str, Any]) -> pd.DataFrame:
    return pd.DataFrame({"setting": list(settings),
                         "value": [repr(v) if not isinstance(v, str) else v
                                   for v in settings.values()]})


def write_report(result: ExperimentResult, directory: Path, run_info: dict[str, Any],
                 figures: list[Path]) -> Path:
    """Write ``report.html`` into ``directory`` from ``result`` and the PNG ``figures``
    already written there; return its path."""
    estimator = result.estimator
    validation = [name for name in result.records if name != result.train_record]
    checked = (f", checked on {html.escape(', '.join(validation))}" if validation else "")
    sections = [f"<h1>skgp_ehsi: a model identified on {html.escape(result.train_record)}"
                f"{checked}</h1>",
                "<h2>Run</h2>" + _table(pd.DataFrame({"": list(run_info),
                                                     "value": [_plain(v) for v in
                                                               run_info.values()]}))]
    sections.append("<h2>Equations</h2>")
    for report in result.models:
        sections.append(f"<h3>{html.escape(report.name)} ({report.complexity} nodes)</h3>"
                        f'<code class="equation">{html.escape(report.equation)}</code>')
    sections.append("<h2>Errors per record</h2>"
                    "<p>One-step and free-run errors of every model on every record (the "
                    "training record and the validation records it never saw).</p>")
    metrics = result.metrics_frame()
    sections.append(_table(metrics.drop(columns=[c for c in ("equation",) if c in metrics])))
    sections.append("<h2>How firm the choice is</h2><p>"
                    + html.escape(stability_sentence(result.stability)) + "</p>")
    sections.append("<h2>Figures</h2>")
    sections += [_figure(path) for path in figures if path.suffix == ".png" and path.exists()]
    sections.append("<h2>Candidates</h2><div class=\"scroll\">" + _table(result.candidates)
                    + "</div>")
    sections.append("<h2>GP runs</h2>" + _table(estimator.runs_.drop(columns="program"),
                                                index=True))
    sections.append("<h2>Pareto front</h2><div class=\"scroll\">"
                    + _table(estimator.pareto_front_.drop(columns="program")) + "</div>")
    sections.append("<h2>Settings</h2>" + _table(_settings(result.settings)))
    sections.append("<h2>Versions</h2>" + _table(pd.DataFrame(
        {"package": list(versions()), "version": list(versions().values())})))
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<title>skgp_ehsi report</title><style>" + _STYLE + "</style></head><body>\n"
            + "\n".join(sections) + "\n</body></html>\n")
    path = directory / REPORT_NAME
    path.write_text(page, encoding="utf-8")
    return path
