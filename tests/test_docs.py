"""The README and the pages under docs/ agree with the files they point to and the data they show.

- every relative link and image path of README.md, training/README.md and docs/*.md resolves to
  a file of the repository (and an anchor to a heading of the page it names);
- README.md stays a front door: at most 12,000 characters, no timestamps;
- the README's results table shows rows and columns of the main job's table
  (docs/results/search_results.md), and every cell of it is the landed
  docs/results/search_results.csv formatted as training/search.py formats it;
- docs/performance.md carries the benchmark suite's tables as `python -m benchmarks.run` wrote
  them (docs/benchmarks/results.md).
"""

from __future__ import annotations

import csv
import math
import re
from collections import Counter
from pathlib import Path

import pytest

from training.evaluate import format_cell
from training.search import SEARCH_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, ROOT / "training" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RESULTS_MD = ROOT / "docs" / "results" / "search_results.md"
RESULTS_CSV = ROOT / "docs" / "results" / "search_results.csv"
BENCH_MD = ROOT / "docs" / "benchmarks" / "results.md"
PERFORMANCE_MD = ROOT / "docs" / "performance.md"

README_MAX_CHARS = 12_000

#: [text](target) and ![alt](target), the target up to whitespace or ")"; an optional "title".
LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
#: Reference definitions: [label]: target
REF_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
HTML_SRC = re.compile(r"""<(?:img|a)\b[^>]*?\b(?:src|href)=["']([^"']+)["']""", re.IGNORECASE)
EXTERNAL = re.compile(r"^(?:[a-z][a-z0-9+.-]*:|//)", re.IGNORECASE)
TIMESTAMP = re.compile(r"\bUTC\b|\b(?:19|20)\d\d-\d\d-\d\d\b")


def prose_lines(text: str) -> list[str]:
    """The lines outside fenced code blocks, inline code spans blanked out."""
    out, fence = [], None
    for line in text.splitlines():
        m = re.match(r"^\s{0,3}(`{3,}|~{3,})", line)
        if m:
            if fence is None:
                fence = m.group(1)[0] * len(m.group(1))
            elif m.group(1).startswith(fence):
                fence = None
            continue
        if fence is None:
            out.append(re.sub(r"(`+)(?!`).*?(?<!`)\1(?!`)", "", line))
    return out


def link_targets(page: Path) -> list[str]:
    lines = prose_lines(page.read_text(encoding="utf-8"))
    targets = []
    for line in lines:
        targets += LINK.findall(line)
        targets += HTML_SRC.findall(line)
        m = REF_DEF.match(line)
        if m:
            targets.append(m.group(1))
    return targets


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip()).lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    seen: Counter[str] = Counter()
    out = set()
    for line in prose_lines(page.read_text(encoding="utf-8")):
        m = re.match(r"^\s{0,3}#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            s = slug(m.group(1))
            out.add(s if seen[s] == 0 else f"{s}-{seen[s]}")
            seen[s] += 1
    return out


def page_id(page: Path) -> str:
    return str(page.relative_to(ROOT))


def test_the_pages_exist():
    names = {p.name for p in PAGES}
    for name in ("physics.md", "training.md", "studies.md", "performance.md", "distributed.md"):
        assert name in names, f"docs/{name} is missing"


@pytest.mark.parametrize("page", PAGES, ids=page_id)
def test_every_relative_link_and_image_resolves(page: Path):
    targets = link_targets(page)
    assert targets or page != README, "README.md: no links found (parser?)"
    broken = []
    for target in targets:
        if EXTERNAL.match(target):
            continue
        path, _, fragment = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if ROOT not in file.parents and file != ROOT:
            broken.append(f"{target} (outside the repository)")
        elif not file.is_file():
            broken.append(f"{target} (no such file)")
        elif fragment and file.suffix == ".md" and fragment not in anchors(file):
            broken.append(f"{target} (no heading with that anchor in {page_id(file)})")
    assert not broken, f"{page_id(page)}: " + "; ".join(broken)


def test_the_link_checker_sees_what_it_must(tmp_path: Path):
    page = tmp_path / "probe.md"
    page.write_text(
        "![gif](docs/a.gif) [page](docs/b.md#part) [site](https://example.org) `[code](nope.md)`\n"
        "```\n[fenced](nope.md)\n```\n[ref]: docs/c.png\n",
        encoding="utf-8",
    )
    assert link_targets(page) == ["docs/a.gif", "docs/b.md#part", "https://example.org", "docs/c.png"]
    assert slug("Walking, foot by foot (MODEL.md §9)") == "walking-foot-by-foot-modelmd-9"
    assert slug("The `decorator_mount` option") == "the-decorator_mount-option"


def test_readme_is_short():
    n = len(README.read_text(encoding="utf-8"))
    assert n <= README_MAX_CHARS, f"README.md has {n} characters, the aim is ≤ {README_MAX_CHARS}"


@pytest.mark.parametrize("page", [README, *sorted((ROOT / "docs").glob("*.md"))], ids=page_id)
def test_no_timestamps(page: Path):
    """Times of reruns and dates belong in the git log, not in the pages."""
    hits = [line for line in page.read_text(encoding="utf-8").splitlines() if TIMESTAMP.search(line)]
    assert not hits, f"{page_id(page)}: " + " | ".join(hits)


# --- the results table ----------------------------------------------------------------------


def tables(text: str) -> list[list[str]]:
    """Markdown tables as lists of their lines (outside code blocks)."""
    out, current = [], []
    for line in [*prose_lines(text), ""]:
        if line.startswith("|"):
            current.append(line.rstrip())
        elif current:
            out.append(current)
            current = []
    return out


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def results_table(text: str, where: str) -> list[str]:
    found = [t for t in tables(text) if cells(t[0])[:2] == ["#", "run"]]
    assert len(found) == 1, f"{where}: expected one results table ('| # | run | …'), found {len(found)}"
    return found[0]


def csv_value(text: str):
    """A CSV cell back to the value the search's row held (csv.DictWriter wrote str(value))."""
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def formatted(row: dict[str, str], key, fmt: str) -> str:
    """The cell as training.evaluate.markdown_table writes it (a tuple key: values joined by '/')."""
    keys = key if isinstance(key, tuple) else (key,)
    return "/".join(format_cell(csv_value(row[k]), fmt) for k in keys)


def test_readme_results_table_is_the_main_jobs_table():
    """The README shows some rows and columns of the main job's table: each of its rows is the
    landed table's row of that rank, restricted to the README's columns."""
    header, _, *body = results_table(README.read_text(encoding="utf-8"), "README.md")
    l_header, _, *l_body = results_table(RESULTS_MD.read_text(encoding="utf-8"), page_id(RESULTS_MD))
    heads, l_heads = cells(header), cells(l_header)
    missing = [h for h in heads if h not in l_heads]
    assert not missing, f"README columns the main job's table does not have: {missing}"
    landed = {cells(line)[0]: dict(zip(l_heads, cells(line))) for line in l_body}
    assert len(body) >= 4, "the README's results table shows too few runs"
    for line in body:
        row = dict(zip(heads, cells(line)))
        want = landed.get(row["#"])
        assert want is not None, f"no run of rank {row['#']} in docs/results/search_results.md"
        assert row == {h: want[h] for h in heads}, (
            f"README row {row['#']} differs from docs/results/search_results.md: copy it from there")


def test_readme_results_table_equals_the_landed_csv():
    header, rule, *body = results_table(README.read_text(encoding="utf-8"), "README.md")
    assert set(rule.replace(" ", "")) <= set("|-:"), rule
    columns = {h: (key, fmt) for key, h, fmt in SEARCH_COLUMNS}
    heads = cells(header)
    unknown = [h for h in heads if h not in columns]
    assert not unknown, f"table columns that training/search.py does not write: {unknown}"
    with open(RESULTS_CSV, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    by_rank = {row["rank"]: row for row in rows}
    assert len(body) <= len(rows), f"the table has {len(body)} runs, the CSV {len(rows)}"
    mismatches = []
    for line in body:
        values = cells(line)
        assert len(values) == len(heads), line
        row = by_rank.get(values[heads.index("#")])
        assert row is not None, f"no CSV row of rank {values[0]}"
        for head, shown in zip(heads, values):
            key, fmt = columns[head]
            missing = [k for k in (key if isinstance(key, tuple) else (key,)) if k not in row]
            assert not missing, f"column {head!r}: the CSV has no {missing}"
            want = formatted(row, key, fmt)
            if shown != want:
                mismatches.append(f"{row['run']} / {head}: table {shown!r}, CSV {want!r}")
    assert not mismatches, "; ".join(mismatches)


def test_the_csv_comparison_catches_a_changed_number():
    row = {"distance": "9.960022684155403", "cot": "inf", "gait": "True", "period": "",
           "falls": "0", "env_share": "0.17639057416404003"}
    columns = {key: fmt for key, _, fmt in SEARCH_COLUMNS if not isinstance(key, tuple)}
    assert formatted(row, "distance", columns["distance"]) == "9.960"
    assert formatted(row, "cot", columns["cot"]) == "inf"
    assert formatted(row, "gait", columns["gait"]) == "yes"
    assert formatted(row, "period", columns["period"]) == "–"
    assert formatted(row, "falls", columns["falls"]) == "0"
    assert formatted(row, "env_share", columns["env_share"]) == "18%"
    assert formatted({**row, "distance": "9.97"}, "distance", columns["distance"]) != "9.960"
    assert math.isinf(csv_value("inf"))


# --- the benchmark suite's tables -----------------------------------------------------------


def test_performance_page_carries_the_suites_tables_unchanged():
    """docs/performance.md quotes docs/benchmarks/results.md after its header (the title and
    the `- key: value` lines of the machine) between two markers; rerunning the suite and not
    the page, or editing the page's copy, fails here."""
    lines = BENCH_MD.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines) and (lines[i].startswith("# ") or not lines[i].strip()
                              or re.match(r"^- [\w ]+: ", lines[i])):
        i += 1
    suite = "\n".join(lines[i:]).strip()
    page = PERFORMANCE_MD.read_text(encoding="utf-8")
    m = re.search(r"<!-- benchmarks.run: begin -->\n(.*?)\n<!-- benchmarks.run: end -->", page, re.S)
    assert m, "docs/performance.md lacks the <!-- benchmarks.run: begin/end --> block"
    assert m.group(1).strip() == suite, "docs/performance.md's copy differs from docs/benchmarks/results.md"
