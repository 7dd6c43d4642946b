"""The documentation site builds from ``docs/`` with warnings as errors (every internal
link and heading anchor resolved, every docstring of the API reference rendered: one that
is not valid reStructuredText fails the build), the notebooks of ``examples/`` are pages
of it with their figures, and every relative link of the README names a file of the
repository."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_docs_build_with_warnings_as_errors(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           "-d", str(tmp_path / "doctrees"), "docs", str(tmp_path / "html")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-5000:]
    assert (tmp_path / "html" / "index.html").exists()
    assert (tmp_path / "html" / "api" / "generated" / "master.cli.html").exists()
    # the notebooks, rendered with their stored outputs: each inline figure an image of the page
    import nbformat
    for notebook in sorted((ROOT / "examples").glob("*.ipynb")):
        page = (tmp_path / "html" / "examples" / f"{notebook.stem}.html").read_text(encoding="utf-8")
        figures = sum("image/png" in o.get("data", {}) for c in nbformat.read(notebook, as_version=4).cells
                      if c.cell_type == "code" for o in c.outputs)
        images = re.findall(r'<img [^>]*src="([^"]+\.png)"', page)
        assert figures and len(images) == figures, (notebook.name, figures, images)
        assert all((tmp_path / "html" / "examples" / src).is_file() for src in images)


def test_a_docstring_that_is_not_restructuredtext_fails_the_build(tmp_path):
    """The class of fault the API reference once hid (a docstring shown as a literal block
    instead of failing): the site's own configuration, a module whose docstring writes a
    magnitude as |x| (an undefined substitution), -W: the build fails and names it."""
    pytest.importorskip("sphinx")
    src = tmp_path / "src"
    src.mkdir()
    (src / "badly_written.py").write_text('"""The magnitude |x| of x, in ft."""\n')
    (src / "conf.py").write_text(
        "import sys\nfrom pathlib import Path\n"
        f"exec(compile(Path({str(ROOT / 'docs' / 'conf.py')!r}).read_text(), 'conf.py', 'exec'))\n"
        "sys.path.insert(0, str(Path(__file__).parent))\n")
    (src / "index.rst").write_text("Index\n=====\n\n.. automodule:: badly_written\n")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", str(src), str(tmp_path / "html")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert "badly_written" in proc.stderr and 'Undefined substitution referenced: "x"' in proc.stderr, proc.stderr


def test_readme_links_name_files_of_the_repository():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert targets
    missing = [t for t in targets if "://" not in t and not (ROOT / t).exists()]
    assert not missing, missing


def test_readme_is_a_front_page():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 300
    first_figure = next(i for i, line in enumerate(lines, 1) if line.startswith("!["))
    assert first_figure <= 80
