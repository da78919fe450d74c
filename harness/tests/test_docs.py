"""What the README and the shipped files tell a new user is true (issue 19 item 5)."""
from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

from tvh_helpers import fmu_path  # noqa: F401 (fixture)
from tvharness.fmu import read_description

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _number(text: str) -> float:
    return float(text.replace("−", "-"))


def test_the_fmpy_snippet_prints_the_row_of_the_table_beside_it(fmu_path):  # noqa: F811
    block = README.split("**fmpy**", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    code = block.replace('"dist/TrackedVehicle.fmu"', repr(str(fmu_path)))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md (fmpy snippet)", "exec"), {})
    printed = [float(x) for x in out.getvalue().split()]
    row = re.search(r"^\| right 4/2 rad/s \|.*\| ([^|]+) \|$", README, re.M)
    table = [_number(x) for x in row.group(1).split(",")]  # the last column: the FMU's defaults
    assert len(printed) == 3 and printed == pytest.approx(table, abs=6e-6), (printed, table)


def test_the_readme_says_which_interfaces_the_fmu_has(fmu_path):  # noqa: F811
    md = read_description(fmu_path).md
    assert md.coSimulation is not None and md.modelExchange is not None
    assert "no Model Exchange interface" not in README
    simulink = README.split("**Simulink on Windows**", 1)[1].split("A Simulink on Linux", 1)[0]
    assert "Model Exchange" in simulink and "Co-Simulation" in simulink


def test_every_document_the_shipped_files_cite_exists():
    files = [ROOT / "README.md", ROOT / "ARCHITECTURE.md", ROOT / "Makefile"]
    for pattern in ("calibrations/*.toml", "paths/*", "sweeps/*", "docs/*.md", "experiments/*.json",
                    "harness/tvharness/**/*.py", "data/borealtc/*.md"):
        files += sorted(p for p in ROOT.glob(pattern) if p.is_file())  # paths/husky/ is a folder
    cited = {}
    for f in files:
        for m in re.finditer(r"\bdocs/[A-Za-z0-9_.-]+\.md\b", f.read_text(encoding="utf-8", errors="replace")):
            cited.setdefault(m.group(0), f.relative_to(ROOT))
    assert cited  # the scan sees the citations
    missing = {d: str(f) for d, f in cited.items() if not (ROOT / d).is_file()}
    assert missing == {}
