"""docs/design.md exists and every ``docs/design.md §N`` cited in the sources is one of its sections."""
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]
DESIGN = ROOT / "docs" / "design.md"


def _sources():
    for sub in ("python", "cpp", "tests", "benchmarks"):
        for p in (ROOT / sub).rglob("*"):
            if p.suffix in (".py", ".hpp", ".cpp", ".md") and p.is_file():
                yield p
    yield ROOT / "README.md"


def test_design_sections_cited_exist():
    sections = set(re.findall(r"^## §(\d+)", DESIGN.read_text(), flags=re.M))
    assert {str(k) for k in range(1, 10)} <= sections
    cited = {}
    for p in _sources():
        text = p.read_text(errors="replace")
        assert "DESIGN.md" not in text or p.name == "test_design_doc.py", f"{p}: cites DESIGN.md"
        for a, b in re.findall(r"docs/design\.md §(\d+)(?:-(\d+))?", text):
            for k in filter(None, (a, b)):
                cited.setdefault(k, p)
    assert cited, "no source cites docs/design.md"
    missing = {k: str(p) for k, p in cited.items() if k not in sections}
    assert not missing, f"cited sections missing from docs/design.md: {missing}"
