"""The figures the README and the scripts quote are the ones BENCHMARKS.md gives."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BENCHMARKS = (ROOT / "BENCHMARKS.md").read_text(encoding="utf-8")


def _section(text: str, title: str) -> str:
    start = text.index(f"## {title}")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else None]


def _tables(text: str) -> list[list[list[str]]]:
    """Every Markdown table of ``text``: rows of stripped cells, the separator dropped."""
    out, rows = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            cells = [c.strip().strip("*") for c in line.strip().strip("|").split("|")]
            if not all(set(c) <= set("-: ") for c in cells):
                rows.append(cells)
        elif rows:
            out.append(rows)
            rows = []
    return out


def test_the_readme_quotes_the_latest_trailer_figures():
    """The trailer family's last table (the latest run) is the one the README quotes."""
    section = _section(BENCHMARKS, "Growth with size")
    latest = [t for t in _tables(section) if t[0][:2] == ["N", "appell, structured (s)"]][-1]
    time = {row[0]: row[1] for row in latest[1:]}
    after = section[section.rindex("| N | appell, structured (s) |"):]
    growth = re.search(r"Growth N\^(\d+(?:\.\d+)?)", after).group(1)
    said = re.search(r"Five trailers took ([\d.]+) s and ten ([\d.]+) s in the latest run in\s+"
                     r"BENCHMARKS\.md[^,]*, growing as N\^(\d+(?:\.\d+)?)", README)
    assert said, "the README no longer quotes the trailer figures"
    assert said.groups() == (time["5"], time["10"], growth)


def test_every_figure_beside_benchmarks_md_is_in_it():
    """A README paragraph that cites BENCHMARKS.md quotes only figures BENCHMARKS.md has."""
    for paragraph in README.split("\n\n"):
        if "BENCHMARKS.md" not in paragraph:
            continue
        for figure in re.findall(r"(\d+(?:\.\d+)?) s\b|N\^(\d+(?:\.\d+)?)", paragraph):
            value = figure[0] or figure[1]
            assert value in BENCHMARKS, f"README quotes {value}, BENCHMARKS.md does not"


def test_the_quick_benchmark_takes_what_the_script_says():
    """throughput.py --quick: the time in BENCHMARKS.md's command line is its help's."""
    said = re.search(r"benchmarks/throughput\.py\s+#[^\n]*--quick: about ([^;)\n]+)",
                     BENCHMARKS)
    assert said, "BENCHMARKS.md no longer says how long --quick takes"
    script = (ROOT / "benchmarks" / "throughput.py").read_text(encoding="utf-8")
    helped = re.search(r'"--quick".*?help="[^"]*about ([^"]+)"', script, re.S)
    assert helped and helped.group(1) == said.group(1).strip()
