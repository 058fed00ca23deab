"""The documentation points only at what is there: every relative link of README.md and the
pages under docs/ resolves to a file or folder of the repository (and a ``#section`` to a heading
of that page), and no page or docstring names a repository file (``CONVENTIONS.md``,
``ca2t_core/...py``) that does not exist."""
import ast
import io
import re
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), *sorted(ROOT.glob("*/README.md"))]
SOURCES = [ROOT / "build.py", *(p for folder in ("ca2t_core", "blender_addon", "ca2t_headless", "render_scripts",
                                                 "benchmarks", "tests", "examples")
                                for p in sorted((ROOT / folder).rglob("*.py")))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
# a repository path in backticks (`ca2t_core/model/metrics.py`), or any name of a Markdown file
PATH = re.compile(r"`([\w.-]+(?:/[\w.-]+)+\.(?:py|md|json|jsonl|pt|png|txt|toml|csv))`")
MARKDOWN = re.compile(r"(?<![\w/.-])([\w./-]*[\w-]\.md)\b")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation but ``-`` and ``_`` dropped,
    spaces to ``-``."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set:
    return {slug(line.lstrip("#")) for line in page.read_text().splitlines() if line.startswith("#")}


def resolves(ref: str, page: Path) -> bool:
    """``ref`` names a file of the repository: relative to the page, to the root or (a bare name
    such as ``ARCHITECTURE.md``) to docs/. What a command writes (``out/demo.json``,
    ``DIR/splits.json``) is not a file of the repository and is skipped."""
    first = ref.split("/")[0]
    if "/" in ref and (first == "out" or first.isupper()):
        return True
    return any((base / ref).exists() for base in (page.parent, ROOT, ROOT / "docs"))


def prose(path: Path) -> str:
    """A page's text, or a source file's docstrings and comments (not its string literals: a
    command may write a file named ``ladder.md``)."""
    text = path.read_text()
    if path.suffix != ".py":
        return text
    tree = ast.parse(text)
    docs = [ast.get_docstring(node) or "" for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))]
    comments = [tok.string for tok in tokenize.generate_tokens(io.StringIO(text).readline)
                if tok.type == tokenize.COMMENT]
    return "\n".join(docs + comments)


def test_every_relative_link_of_the_pages_resolves():
    broken = []
    for page in PAGES:
        for target in LINK.findall(page.read_text()):
            if re.match(r"[a-z]+:", target):   # http:, https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path) if path else page
            if not dest.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such section)")
    assert broken == []


def test_no_page_or_docstring_names_a_file_that_is_not_there():
    missing = []
    for path in PAGES + [p for p in SOURCES if p != Path(__file__).resolve()]:
        text = prose(path)
        named = set(PATH.findall(text)) | set(MARKDOWN.findall(text)) if path.suffix == ".md" else \
            set(MARKDOWN.findall(text))
        missing += [f"{path.relative_to(ROOT)}: {ref}" for ref in sorted(named) if not resolves(ref, path)]
    assert missing == []
