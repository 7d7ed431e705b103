"""The reference site builds with warnings as errors and documents every public name (``make docs``).

``sphinx-build -W --keep-going -b html docs OUT`` (docs/conf.py) must exit 0: a docstring with broken reST, a
cross-reference with two targets or an object described twice fails it. The API pages generated from the
docstrings must then hold every name of the public modules' ``__all__`` (``silowf``, ``silowf.campaign``,
``silowf.io``, ``silowf.export``, ``cg``) as a documented object, with its docstring's text.
"""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx", reason="sphinx is not installed (the docs extra: pip install -e '.[docs]')")
pytest.importorskip("myst_parser", reason="myst-parser is not installed (the docs extra: pip install -e '.[docs]')")

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
PUBLIC = ("silowf", "silowf.campaign", "silowf.io", "silowf.export", "cg")
_OBJECT_ID = re.compile(r'<dt class="sig sig-object py" id="([^"]+)"')


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("docs") / "html"
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", "docs", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, f"sphinx-build failed (exit {proc.returncode}):\n{proc.stderr[-6000:]}"
    return out


def _documented(site: Path) -> dict[str, str]:
    """Every object the API pages describe: its full name -> the page (HTML) describing it."""
    pages = {p: p.read_text(encoding="utf-8") for p in sorted((site / "reference").glob("*.html"))}
    return {oid: html for html in pages.values() for oid in _OBJECT_ID.findall(html)}


def test_site_has_every_guide_and_api_page(site):
    for guide in sorted((ROOT / "docs").glob("*.md")):
        assert (site / guide.with_suffix(".html").name).is_file(), f"{guide.name} is not part of the site"
    index = (site / "index.html").read_text(encoding="utf-8")
    for page in ("silowf", "rundir", "scene", "campaign", "dumps", "cg"):
        assert (site / "reference" / f"{page}.html").is_file()
    assert "reference/index.html" in index


def test_every_public_name_is_documented(site):
    documented = _documented(site)
    modules = {name: importlib.import_module(name) for name in PUBLIC}
    missing = []
    for mod_name, module in modules.items():
        for name in module.__all__:
            obj = getattr(module, name)
            # a re-export counts where the module it comes from among PUBLIC documents it (silowf.ExportResult)
            homes = [m for m, mod in modules.items() if getattr(mod, name, None) is obj]
            if not any(f"{home}.{name}" in documented for home in [mod_name, *homes]):
                missing.append(f"{mod_name}.{name}")
    assert not missing, f"public names without an entry in the API reference: {missing}"


def test_api_pages_carry_the_docstrings(site):
    documented = _documented(site)
    run_page = documented["silowf.run"]
    assert "wall_time_limit_s" in run_page and "summary.json" in run_page  # silowf.run's docstring, its units
    cg_page = documented["cg.CoarseGraining"]
    for name in ("cg.CoarseGraining.compute", "cg.Kernel", "cg.AxisymmetricGrid", "cg.CartesianGrid", "cg.Contacts",
                 "cg.Fields.to_hdf5"):
        assert documented.get(name) is cg_page, f"{name} is not on the cg page"
    assert "COMPRESSIVE-POSITIVE" in cg_page  # the stress sign convention of CoarseGraining's docstring
    assert "silowf.rundir.RunSummary" in documented and "silowf.resolved.ResolvedRecord" in documented
    assert "silowf.scene.Scene" in documented and "silowf.importer.run_import.import_run" in documented
