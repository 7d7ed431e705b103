"""The campaign's pre-run estimate (``campaign run --dry-run``): the throughput model of its engine, named and
said calibrated or not, and a wall time with the runs at once that will be used."""

from __future__ import annotations

import os
import re

import pytest

from silowf.campaign.executors import _fmt_s
from silowf.cli import main

REFERENCE = """
    name: ref-est
    base: scenes/tiny.yaml
    set: {engine: reference, grains.shape: rod, grains.aspect_ratio: 3, grains.representation: exact}
    grid:
      silo.orifice_diameter: ["4.5 d*", "5 d*"]
    repeats: 2
"""


@pytest.fixture(autouse=True)
def four_cores_and_an_empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv("SILOWF_CACHE_DIR", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 4)


def dry_run(path, out, capsys, *extra: str) -> str:
    assert main(["campaign", "run", str(path), "-o", str(out), "--dry-run", *extra]) == 0
    return capsys.readouterr().out


def estimate_line(text: str) -> re.Match:
    m = re.search(r"estimate \(silowf\.cost; engine time only\): (\S+) grain-steps, (\S+) CPU-h; ≈ (\S+) wall here "
                  r"with (\d+) run\(s\) at a time", text)
    assert m, text
    return m


def test_a_reference_campaign_is_estimated_with_the_reference_model(write_campaign, tmp_path, capsys):
    text = dry_run(write_campaign(REFERENCE), tmp_path / "o", capsys)
    estimate_line(text)
    assert "LIGGGHTS" not in text
    assert ("model for 4 run(s): reference engine, rod-exact, 1 thread: 1.5 CPU µs per grain-step (uncalibrated on "
            "this host; default from this study's runs on a loaded 2-core host)") in text


def test_max_parallel_sets_the_runs_at_once_of_the_wall_figure(write_campaign, tmp_path, capsys):
    from silowf.campaign import load_campaign, plan_estimate
    path = write_campaign(REFERENCE)
    e = plan_estimate(load_campaign(path))
    total, longest = e["wall_s"], max(e["per_run_wall_s"].values())
    one = estimate_line(dry_run(path, tmp_path / "o", capsys, "--max-parallel", "1"))
    two = estimate_line(dry_run(path, tmp_path / "o", capsys, "--max-parallel", "2"))
    every = estimate_line(dry_run(path, tmp_path / "o", capsys))  # default: cores // ranks_per_run = 4
    assert (one[4], two[4], every[4]) == ("1", "2", "4")
    assert one[1] == two[1] and one[2] == two[2]  # the same work and CPU time
    assert (one[3], two[3]) == (_fmt_s(total), _fmt_s(total / 2))  # one run at a time: twice the wall of two
    # 4 runs on 4 cores: each run on its own core, so the campaign lasts as long as its longest run
    assert total / 4 < longest and every[3] == _fmt_s(longest)
