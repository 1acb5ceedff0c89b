"""README.md keeps its promises: the fresh-machine commands CI runs, the headline figures."""

import json
import re
from pathlib import Path

from benchmarks.headline import RESULTS, readme_block

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text(encoding="utf-8")


def _fresh_machine_commands() -> list[str]:
    block = re.search(r"```bash\n(.*?)```", README, re.S).group(1)
    return [line for line in block.splitlines() if line and not line.startswith("#")]


def test_ci_runs_the_readmes_two_commands_in_a_new_environment():
    commands = _fresh_machine_commands()
    assert len(commands) == 2, commands
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    for command in commands:
        assert command in ci.splitlines(), command
    assert "python -m venv" in ci and "source" in ci


def test_the_headline_is_written_from_its_results_file():
    # Regenerate both with: python -m benchmarks.headline, then paste its printed block.
    block = re.search(r"<!-- headline -->\n(.*?)\n<!-- /headline -->", README, re.S)
    assert block is not None, "README.md lost its headline markers"
    document = json.loads((RESULTS / "headline.json").read_text(encoding="utf-8"))
    assert block.group(1) == readme_block(document)


def test_the_quickstart_in_the_readme_is_the_example_file():
    example = (REPO / "examples" / "quickstart.py").read_text(encoding="utf-8")
    snippet = re.search(r"```python\n(import numpy as np\n.*?)```", README, re.S).group(1)
    for line in snippet.splitlines():
        if line and not line.startswith("print"):
            assert line in example, line
