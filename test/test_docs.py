"""The documentation stands on its own and agrees with the code.

- every ``docs/method.md §N`` (or ``§N.M``) cited in the code, tests, configs or docs
  is a section of docs/method.md;
- every relative Markdown link in README.md and docs/ points at a file of the
  repository (and at a heading of it, with ``#anchor``);
- nothing refers to a file outside the repository;
- the README stays a README (at most 300 lines).
"""

from __future__ import annotations

import pathlib
import re
import subprocess

REPO = pathlib.Path(__file__).resolve().parents[1]
METHOD = REPO / "docs" / "method.md"
SECTION_REF = re.compile(r"docs/method\.md\s*((?:§\s*\d+(?:\.\d+)?(?:\s*(?:,|-|and)\s*)?)+)")


def tracked_files() -> list[pathlib.Path]:
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                         cwd=REPO, capture_output=True, text=True, check=True).stdout
    return [REPO / line for line in out.splitlines() if (REPO / line).is_file()]


def method_sections() -> set[str]:
    """Section numbers of docs/method.md ("7", "7.4", ...) from its headings."""
    heads = re.findall(r"^#{2,3} (\d+(?:\.\d+)?) ", METHOD.read_text(), flags=re.M)
    return set(heads)


def cited_sections(text: str) -> list[str]:
    return [n for m in SECTION_REF.finditer(text) for n in re.findall(r"\d+(?:\.\d+)?",
                                                                        m.group(1))]


def _text_files() -> list[pathlib.Path]:
    keep = {".py", ".md", ".rst", ".yaml", ".yml", ".xml", ".sh", ".txt", ".cfg", ".toml",
            ".ini", ".msg", ".srv", ".action"}
    return [p for p in tracked_files() if p.suffix in keep or p.name == "Makefile"]


def test_method_has_its_numbered_sections():
    sections = method_sections()
    assert {str(n) for n in range(1, 13)} <= sections
    assert {"6.1", "6.4", "7.1", "7.6", "8.1", "8.5"} <= sections


def test_every_cited_method_section_exists():
    sections = method_sections()
    cited = {}
    for path in _text_files():
        if path.name == "test_docs.py":
            continue
        for n in cited_sections(path.read_text(errors="replace")):
            cited.setdefault(n, path.relative_to(REPO))
    missing = {n: str(p) for n, p in cited.items() if n not in sections}
    assert missing == {}
    assert len(cited) >= 10         # the code really points into the method


def test_the_citation_pattern_reads_lists_and_ranges():
    assert cited_sections("(docs/method.md §3, §7.3, §7.4)") == ["3", "7.3", "7.4"]
    assert cited_sections("docs/method.md §4-§10 and more") == ["4", "10"]
    assert cited_sections("see docs/method.md §99") == ["99"]


def _anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    h = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return h.replace(" ", "-")


def test_relative_links_resolve():
    bad = []
    for doc in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)\s]+)\)", doc.read_text()):
            if re.match(r"[a-z]+://", target) or target.startswith("mailto:"):
                continue
            path, _, anchor = target.partition("#")
            dest = (doc.parent / path).resolve() if path else doc
            if not dest.exists():
                bad.append(f"{doc.name}: {target}")
            elif anchor and dest.suffix == ".md":
                heads = re.findall(r"^#+ (.+)$", dest.read_text(), flags=re.M)
                if anchor not in {_anchor(h) for h in heads}:
                    bad.append(f"{doc.name}: {target} (no such heading)")
    assert bad == []


def test_nothing_refers_outside_the_repository():
    pattern = re.compile(r"\.\./shared|/work/shared|MODEL\.md|REFERENCE\.md|"
                         r"ROS_INTERFACE\.md|TOOLCHAIN\.md")
    hits = [f"{p.relative_to(REPO)}:{i}" for p in _text_files() if p.name != "test_docs.py"
            for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
            if pattern.search(line)]
    assert hits == []


def test_readme_is_short():
    assert len((REPO / "README.md").read_text().splitlines()) <= 300


# -- the node's parameter tables ----------------------------------------------------------

ROS_TYPES = {"string": str, "double": float, "bool": bool, "int": int}


def _table_rows(text: str, heading: str) -> list[list[str]]:
    """The cells of the Markdown table that follows ``heading``."""
    part = text.split(heading, 1)[1]
    rows = []
    for line in part.splitlines()[1:]:
        if line.startswith("#"):
            break
        if line.startswith("|") and not line.startswith("|---"):
            rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows[1:]                             # without the header row


def _value(text: str) -> object:
    t = text.strip().strip("`").replace(" ", "")
    if t in ("true", "false"):
        return t == "true"
    if t.startswith("'") and t.endswith("'"):
        return t[1:-1]
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        return t


def _spec_table():
    from cdpr_accuracy.ros.config import PARAMETERS
    return PARAMETERS


def test_docs_ros_parameter_table_is_the_code_table():
    params = _spec_table()
    rows = _table_rows((REPO / "docs" / "ros.md").read_text(), "## Parameters")
    names = [r[0].strip("`") for r in rows]
    assert set(names) - {"use_sim_time"} == set(params), names
    for name, typ, default, *_ in rows:
        name = name.strip("`")
        if name == "use_sim_time":
            continue
        spec = params[name]
        assert ROS_TYPES[typ] is spec.type, name
        assert _value(default.split("(")[0]) == spec.default, (name, default, spec.default)


def test_readme_parameter_table_is_the_code_table():
    params = _spec_table()
    rows = _table_rows((REPO / "README.md").read_text(), "#### Parameters")
    names = [r[0].strip("`") for r in rows]
    assert set(names) - {"use_sim_time"} == set(params), names
    for name, typ, text in rows:
        name = name.strip("`")
        if name == "use_sim_time":
            continue
        assert ROS_TYPES[typ] is params[name].type, name
        m = re.search(r"default `?([^;:,`)]+)`?", text)
        if m:
            assert _value(m.group(1).split(" ")[0]) == params[name].default, (name, text)


def test_every_module_docstring_points_into_the_docs():
    """Module docstrings say where the method or the interface is told (docs/ or the
    README), and stay short (no measurement history)."""
    import ast
    bad = []
    for p in sorted((REPO / "cdpr_accuracy").rglob("*.py")):
        doc = ast.get_docstring(ast.parse(p.read_text())) or ""
        if not doc or ("docs/" not in doc and "README" not in doc):
            bad.append(f"{p.relative_to(REPO)}: no docs reference")
        elif len(doc.splitlines()) > 20:
            bad.append(f"{p.relative_to(REPO)}: {len(doc.splitlines())} lines")
    assert bad == []
