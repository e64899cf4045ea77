"""The README's quickstart runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_quickstart_runs(tmp_path, monkeypatch):
    text = README.read_text()
    section = text.split("## Quickstart", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README quickstart", "exec"), {})
    assert (tmp_path / "belief.png").stat().st_size > 0


def test_readme_names_the_two_commands():
    text = README.read_text()
    assert "orienttrack demo" in text
    ci = (README.parent / ".ci" / "run").read_text()
    test_command = [line for line in ci.splitlines() if "pytest" in line and not line.startswith("#")]
    assert len(test_command) == 1 and test_command[0] in text
