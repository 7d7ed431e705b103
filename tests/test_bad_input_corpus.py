"""Every file in tests/corpus/scenes is a bad scene whose first line says the message it must produce.

Each case: ``silowf run`` and ``silowf render`` exit with status 2, print one line naming the key and the
allowed values (no traceback), and write nothing.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from silowf.cli import main

pytestmark = pytest.mark.bad_input
CORPUS = sorted((Path(__file__).parent / "corpus" / "scenes").glob("*.yaml"))


def expected(path: Path) -> str:
    first = path.read_bytes().split(b"\n", 1)[0].decode()
    assert first.startswith("# expect: "), f"{path.name} lacks its '# expect:' line"
    return first[len("# expect: "):].strip()


def test_corpus_is_large():
    assert len(CORPUS) >= 40


@pytest.mark.parametrize("verb", ["run", "render"])
@pytest.mark.parametrize("path", CORPUS, ids=[p.stem for p in CORPUS])
def test_bad_scene(path, verb, tmp_path, capsys, monkeypatch):
    # as on a machine without the superquadric LIGGGHTS build (see silowf engines build-liggghts)
    monkeypatch.setenv("SILOWF_CACHE_DIR", str(tmp_path / "empty-cache"))
    monkeypatch.delenv("SILOWF_LIGGGHTS_SUPERQUADRIC", raising=False)
    out = tmp_path / "out"
    status = main([verb, str(path), "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    msg = [ln for ln in err if ln.startswith("silowf: error:")]
    assert len(msg) == 1 and len(err) == 1, err
    assert expected(path) in msg[0]
    assert str(path) in msg[0] or "superquadric" in msg[0]  # names the file
    assert not out.exists()
    assert not Path("/tmp/silowf-pwned").exists()
