"""The Python API and its reference page agree: every name of ``silowf.__all__`` is in ``docs/api.md`` with the
code's signature, every docstring states its units, and the page's example session runs for real.

The example runs a 20-rod scene on the reference engine, reads its trajectory, coarse-grains one snapshot and
exports it; the test then checks what the session computed: the mass on the (r, z) grid is the grains' mass
less what the kernels of the grains at the wall put beyond the grid (> 95 %, never more), and the export's
points are the grains still in the silo frame by frame.
"""

from __future__ import annotations

import inspect
import json
import re
from pathlib import Path

import pytest

import silowf

API_MD = Path(__file__).resolve().parent.parent / "docs" / "api.md"


def heading_of(name: str) -> str:
    """What ``docs/api.md`` must title the entry of ``name``: ``silowf.name(params) -> return`` for functions
    (parameters with defaults, no annotations), ``silowf.name`` for types."""
    obj = getattr(silowf, name)
    if inspect.isclass(obj):
        return f"silowf.{name}"
    sig = inspect.signature(obj)
    params, star = [], False
    for p in sig.parameters.values():
        if p.kind is p.KEYWORD_ONLY and not star:
            params.append("*")
            star = True
        params.append(p.name if p.default is p.empty else f"{p.name}={p.default!r}")
    return f"silowf.{name}({', '.join(params)}) -> {sig.return_annotation}"


def test_every_public_name_is_documented_with_its_signature():
    headings = re.findall(r"^### `(.+)`$", API_MD.read_text(), flags=re.M)
    assert sorted(headings) == sorted(heading_of(n) for n in silowf.__all__)


@pytest.mark.parametrize("name", silowf.__all__)
def test_docstring_states_units(name):
    doc = inspect.getdoc(getattr(silowf, name)) or ""
    assert len(doc.splitlines()[0]) > 20, f"silowf.{name}: no summary line"
    assert re.search(r"^Units: \S", doc, flags=re.M), f"silowf.{name}: its docstring has no 'Units:' paragraph"


@pytest.mark.slow
def test_example_session_runs(tmp_path, monkeypatch, capsys):
    text = API_MD.read_text()
    session = text.split("## Example session", 1)[1]
    code = re.search(r"```python\n(.*?)```", session, flags=re.S).group(1)
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(code, str(API_MD), "exec"), ns)
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == 4
    run, tr, result = ns["run"], ns["tr"], ns["result"]
    summary = json.loads((tmp_path / "demo-run" / "summary.json").read_text())
    assert isinstance(run, silowf.Run) and run.summary.data == summary and summary["status"] == "finished"
    assert 0.95 * ns["grains_kg"] < ns["grid_mass_kg"] <= ns["grains_kg"] * (1 + 1e-9)
    assert result.points == tuple(int(p.sum()) for p in tr.frames["present"])
    assert result.points[-1] == summary["n_grains_inserted"] - summary["n_grains_discharged"]
    assert (tmp_path / "demo-paraview" / "particles.pvd").is_file()
