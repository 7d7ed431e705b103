"""The bad-input contract, asserted once for every corpus: exit status 2, one message line, nothing touched.

``assert_refused(argv, fragment, watch=[...])`` runs the silowf CLI in-process and checks that it
returned 2, printed exactly one stderr line starting ``silowf: error:`` that contains ``fragment`` (the
field, option or file and what is allowed), no traceback, and that every path under ``watch`` is byte for
byte as before (nothing written, nothing removed, no mtime changed).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from silowf.cli import main


def snapshot(paths: list[Path]) -> dict[str, tuple]:
    """Path → (kind, size, mtime_ns, content) of every file and folder below ``paths``."""
    state: dict[str, tuple] = {}
    for root in paths:
        root = Path(root)
        if not os.path.lexists(root):
            state[str(root)] = ("absent",)
            continue
        todo = [root]
        while todo:
            p = todo.pop()
            st = os.lstat(p)
            if p.is_symlink():
                state[str(p)] = ("link", os.readlink(p))
            elif p.is_dir():
                state[str(p)] = ("dir", st.st_mode)
                try:
                    todo.extend(sorted(p.iterdir()))
                except PermissionError:
                    pass
            elif not stat.S_ISREG(st.st_mode):  # a FIFO, socket or device: never opened
                state[str(p)] = ("special", stat.S_IFMT(st.st_mode))
            else:
                try:
                    content = p.read_bytes() if st.st_size <= 1 << 20 else None
                except (PermissionError, OSError):
                    content = None
                state[str(p)] = ("file", st.st_size, st.st_mtime_ns, content)
    return state


def assert_refused(argv: list[str], fragment: str, capsys, watch: list[Path] = (),
                   status: int = 2) -> str:
    """Run ``silowf argv``; assert the refusal contract; return the message line."""
    before = snapshot(list(watch))
    capsys.readouterr()
    got = main([str(a) for a in argv])
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert got == status, (got, err)
    assert "Traceback" not in captured.err and "Traceback" not in captured.out
    msg = [ln for ln in err if ln.startswith("silowf: error:")]
    assert len(msg) == 1 and len(err) == 1, err
    assert fragment in msg[0], (fragment, msg[0])
    assert snapshot(list(watch)) == before, "a watched path was written or removed"
    return msg[0]
