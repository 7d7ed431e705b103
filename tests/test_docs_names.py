"""Every repository file, CLI verb and Python name that README.md and docs/*.md spell in code exists.

Docs drift silently: a renamed module, a removed benchmark or verb keeps being advertised. This test reads
the code spans and code blocks of the documents and checks each repository path (``silowf/…``,
``benchmarks/…``, ``docs/…`` …, globs allowed), each ``silowf VERB [SUBVERB]`` against the real parser and
each dotted ``silowf.…`` / ``cg.…`` name by import and attribute lookup.
"""

from __future__ import annotations

import argparse
import importlib
import re
import shlex
from pathlib import Path

import pytest

from silowf.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TOP = ("silowf", "cg", "tests", "benchmarks", "scripts", "campaigns", "docs", "templates")
_SPAN = re.compile(r"```.*?```|`[^`\n]+`", re.S)
_PATH = re.compile(r"(?:^|(?<=[\s(\"'=]))((?:%s)/[A-Za-z0-9_./*{}-]*)" % "|".join(TOP))
_NAME = re.compile(r"(?<![\w./-])((?:silowf|cg)(?:\.[A-Za-z_][A-Za-z0-9_]*)+)")
_CLI = re.compile(r"(?:^|(?<=[\s`(]))(?:\.venv/bin/)?silowf ((?:[a-z][a-z-]*)(?: [a-z][a-z-]*)?)")


def code_spans(path: Path) -> list[str]:
    return [m.group(0).strip("`") for m in _SPAN.finditer(path.read_text())]


def _cases(kind: re.Pattern) -> list[tuple[str, str]]:
    out = set()
    for doc in DOCS:
        for span in code_spans(doc):
            for m in kind.finditer(span):
                out.add((doc.name, m.group(1).rstrip(".,;:)")))
    return sorted(out)


def _exists(token: str) -> bool:
    token = token.rstrip("/")
    if re.search(r"\.out(/|$)", token):  # a campaign's output root (CAMPAIGN.out/), written by the command
        return True
    if any(c in token for c in "*{"):
        pattern = re.sub(r"\{[^}]*\}", "*", token)
        return any(ROOT.glob(pattern))
    return (ROOT / token).exists()


@pytest.mark.parametrize("doc,token", _cases(_PATH))
def test_repository_paths_named_in_docs_exist(doc, token):
    assert _exists(token), f"{doc} names {token}, which is not in the repository"


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._subparsers._group_actions if parser._subparsers else ():
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


@pytest.mark.parametrize("doc,words", _cases(_CLI))
def test_cli_verbs_named_in_docs_exist(doc, words):
    verbs = _subcommands(build_parser())
    first, *rest = shlex.split(words)
    assert first in verbs, f"{doc}: 'silowf {first}' is not a command (have: {', '.join(sorted(verbs))})"
    sub = _subcommands(verbs[first])
    if sub and rest:
        assert rest[0] in sub, f"{doc}: 'silowf {first} {rest[0]}' is not a command (have: {', '.join(sorted(sub))})"


@pytest.mark.parametrize("doc,name", _cases(_NAME))
def test_python_names_named_in_docs_exist(doc, name):
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            assert hasattr(obj, attr), f"{doc} names {name}: {'.'.join(parts[:i])} has no {attr}"
            obj = getattr(obj, attr)
        return
    pytest.fail(f"{doc} names {name}, which cannot be imported")


def test_the_check_finds_what_it_checks():
    """The patterns see the README's commands and paths (a broken regex would pass every doc)."""
    assert ("README.md", "scripts/setup.sh") in _cases(_PATH)
    assert any(d == "README.md" and w.startswith("run") for d, w in _cases(_CLI))
    assert not _exists("benchmarks/run_all.py")
