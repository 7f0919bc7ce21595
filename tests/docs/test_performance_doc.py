"""docs/performance.md is written by bench/report.py from the benchmarks' JSON in bench/results/,
and the README's measured tables are the page's: a table there that the page does not hold, line
for line, is a figure stated twice that has drifted."""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "performance.md"


def _report():
    spec = importlib.util.spec_from_file_location("bench_report", ROOT / "bench" / "report.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _tables(text: str) -> list[list[str]]:
    tables, current = [], []
    for line in text.splitlines():
        if line.startswith("|"):
            current.append(line.rstrip())
        elif current:
            tables.append(current)
            current = []
    return tables + ([current] if current else [])


def readme_measured_tables() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    section = re.search(r"^## Measured figures\n(.*?)(?=^## )", text, re.M | re.S)
    assert section, "README.md has no '## Measured figures' section"
    return _tables(section.group(1))


def test_the_page_is_current():
    assert PAGE.read_text() == _report().render(), \
        "docs/performance.md is not current: run python bench/report.py docs/performance.md"


def test_readme_measured_tables_are_the_pages():
    page = PAGE.read_text().splitlines()
    tables = readme_measured_tables()
    assert len(tables) >= 4          # simulator, chip, profile, failsafes
    for t in tables:
        starts = [i for i, line in enumerate(page) if line == t[0]]
        assert any(page[i:i + len(t)] == t for i in starts), \
            f"README.md's table '{t[0]}' differs from docs/performance.md: quote the page's table"


def test_a_drifted_readme_table_is_caught(tmp_path):
    # the comparison sees a single changed figure
    page = PAGE.read_text().splitlines()
    t = readme_measured_tables()[1]
    changed = [t[0], t[1], t[2].replace(t[2].split(" | ")[1], "1", 1)] + t[3:]
    starts = [i for i, line in enumerate(page) if line == changed[0]]
    assert not any(page[i:i + len(changed)] == changed for i in starts)
