"""Bad campaign files and options (issue #19): each is refused by ``silowf campaign run`` with exit status 2,
one message naming the file and the field and what is allowed, and nothing written (the campaign folder,
its default output root and ``-o`` are watched)."""

from __future__ import annotations

import os
import time

import pytest

from silowf.campaign.spec import MAX_RUNS, campaign_from_dict
from silowf.errors import InputError
from silowf.yamlfile import MAX_FILE_BYTES, MAX_YAML_DEPTH

from camphelp import refuse_campaign
from refusal import assert_refused

pytestmark = pytest.mark.bad_input

BASE = "base: scenes/tiny.yaml\n"
PWNED = "/tmp/silowf-pwned"


def frictions(n: int) -> str:
    """A YAML list of ``n`` distinct friction values (n distinct cases)."""
    return "[" + ", ".join(f"{0.1 + i * 1e-4:.4f}" for i in range(n)) + "]"


# name → (campaign file text, fragment of the one message line)
BAD = {
    "grid_inf": (BASE + "grid: {time.max_discharge_time: [1.0, .inf]}\n",
                 "case 1 (max_discharge_time=inf; repeat 0, seed 1001): time.max_discharge_time: must be finite "
                 "and within (0, 10000] s (got inf)"),
    "grid_neg_inf": (BASE + "grid: {time.clog_time: [-.inf]}\n",
                     "time.clog_time: must be finite and within (0, 10000] s (got -inf)"),
    "set_nan": (BASE + "set: {contact.friction: .nan}\n",
                "contact.friction: must be finite and within [0, 2] (got nan)"),
    "grid_1e30": (BASE + "grid: {time.max_discharge_time: [1.0e30]}\n",
                  "time.max_discharge_time: must be finite and within (0, 10000] s (got 1e+30)"),
    "grid_silo_1e200": (BASE + "set: {silo.diameter: 1.0e200}\n",
                        "silo.diameter: must be finite and within [1e-06, 1000] m (got 1e+200 m)"),
    "grid_fill_bypass": (BASE + "set: {grains.count: null, grains.fill_height: 1e9 D_silo}\n",
                         "grains.fill_height: must be finite and within [1e-06, 1000] m"),
    "grid_count_true": (BASE + "grid: {grains.count: [true, 10]}\n",
                        "grains.count: Input should be a valid integer (got True)"),
    "grid_times_repeats": (BASE + f"grid: {{contact.friction: {frictions(1000)}}}\nrepeats: 1000\n",
                           f"come to at least 1000000 runs; at most {MAX_RUNS} runs"),
    "overrides_inflate_repeats": (BASE + f"grid: {{contact.friction: {frictions(200)}}}\n"
                                  "overrides: [{where: {grains.shape: sphere}, repeats: 1000}]\n",
                                  "(after exclude and overrides) come to at least 101000 runs"),
    "seeds_times_grid": (BASE + f"grid: {{contact.friction: {frictions(100)}}}\n"
                         f"seeds: {list(range(1, 1002))}\n", "come to at least 100100 runs"),
    "seeds_repeated": (BASE + "seeds: [5, 6, 5]\n", "seeds: must be distinct (given more than once: 5)"),
    "repeats_true": (BASE + "repeats: true\n", "repeats: Input should be a valid integer (got True)"),
    "ranks_yes": (BASE + "ranks_per_run: yes\n", "ranks_per_run: Input should be a valid integer (got True)"),
    "seeds_bool": (BASE + "seeds: [1, true]\n", "seeds.1: Input should be a valid integer (got True)"),
    "hang_timeout_true": (BASE + "executor: {hang_timeout_s: true}\n",
                          "executor.hang_timeout_s: must be a number within (0, 1e+07] s, not a boolean"),
    "wall_time_inf": (BASE + "executor: {wall_time_limit_s: .inf}\n",
                      "executor.wall_time_limit_s: must be finite and within (0, 1e+07] s (got inf)"),
    "max_parallel_false": (BASE + "executor: {max_parallel: false}\n",
                           "executor.max_parallel: Input should be a valid integer (got False)"),
    "cores_true": (BASE + "cluster: {cores: true}\n", "cluster.cores: Input should be a valid integer (got True)"),
    "queue_newline": (BASE + f'cluster: {{queue: "normal\\n#SBATCH --wrap=touch {PWNED}"}}\n',
                      "cluster.queue: must be a name of letters, digits"),
    "account_semicolon": (BASE + f'cluster: {{account: "proj; touch {PWNED}"}}\n', "cluster.account: must be a name"),
    "python_command_substitution": (BASE + f'cluster: {{python: "python3 $(touch {PWNED})"}}\n',
                                    "cluster.python: must be a path"),
    "local_directory_backticks": (BASE + f'cluster: {{local_directory: "/tmp/`touch {PWNED}`"}}\n',
                                  "cluster.local_directory: must be a path"),
    "log_directory_newline": (BASE + 'cluster: {log_directory: "logs\\nrm -rf ~"}\n',
                              "cluster.log_directory: must be a path"),
    "directive_newline": (BASE + f'cluster: {{job_extra_directives: ["--exclusive\\ntouch {PWNED}"]}}\n',
                          "cluster.job_extra_directives.0: must be a batch option"),
    "directive_dollar": (BASE + f'cluster: {{job_extra_directives: ["--comment=$(touch {PWNED})"]}}\n',
                         "cluster.job_extra_directives.0: must be a batch option"),
    "prologue_newline": (BASE + f'cluster: {{job_script_prologue: ["module load x\\ntouch {PWNED}"]}}\n',
                         "cluster.job_script_prologue.0: must be one line of shell"),
    "memory_newline": (BASE + 'cluster: {memory: "4GB\\n#SBATCH --exclusive"}\n', "cluster.memory: must be a size"),
    "walltime_semicolon": (BASE + "cluster: {walltime: '01:00:00; reboot'}\n",
                           "cluster.walltime: must be HH:MM:SS or D-HH:MM:SS"),
    "interface_space": (BASE + "cluster: {interface: 'ib0 --preload x'}\n", "cluster.interface: must be a network"),
    "scheduler_newline": (BASE + 'executor: {kind: dask, scheduler: "tcp://h:8786\\n--preload evil"}\n',
                          "executor.scheduler: must be a Dask scheduler address"),
    "duplicate_key": (BASE + "repeats: 2\nrepeats: 3\n", "key 'repeats' is given twice in one mapping (line 3)"),
    "duplicate_nested_key": (BASE + "cluster:\n  queue: a\n  queue: b\n", "key 'queue' is given twice"),
    "deep_nesting": (BASE + "set: " + "[" * 10_000 + "]" * 10_000 + "\n",
                     f"nested deeper than {MAX_YAML_DEPTH} levels"),
    "unknown_key": (BASE + "repeat: 2\n", "repeat: unknown key; did you mean 'repeats'?"),
    "unknown_cluster_key": (BASE + "cluster: {queu: normal}\n", "cluster.queu: unknown key; did you mean 'queue'?"),
    "alias": (BASE + "set: &a {grains.count: 5}\nexclude: [*a]\n", "YAML aliases (*name) are not allowed"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_campaign_file(name, camp_dir, tmp_path, capsys):
    refuse_campaign(*BAD[name], camp_dir, tmp_path, capsys)
    assert not os.path.exists(PWNED)


def test_dry_run_refuses_what_run_refuses(camp_dir, tmp_path, capsys):
    f = camp_dir / "c.yaml"
    f.write_text(BAD["grid_inf"][0])
    for argv in (["--dry-run"], ["--dry-run", "--executor", "dask"], []):
        assert_refused(["campaign", "run", f, *argv], "time.max_discharge_time: must be finite", capsys,
                       watch=[tmp_path])


def test_huge_grid_times_repeats_is_refused_arithmetically(write_campaign, tmp_path, capsys):
    # 1000 cases × 1000 repeats: the cap is decided from the counts, before any case is expanded
    f = write_campaign(BAD["grid_times_repeats"][0])
    for verb in (["run", "--dry-run"], ["status"]):
        t0 = time.monotonic()
        assert_refused(["campaign", *verb, f], "come to at least 1000000 runs", capsys, watch=[tmp_path])
        assert time.monotonic() - t0 < 1.0


def test_200000_seeds(camp_dir, tmp_path, capsys):
    seeds = list(range(1, 200_001))
    t0 = time.monotonic()
    with pytest.raises(InputError, match=f"come to at least 200000 runs; at most {MAX_RUNS}"):
        campaign_from_dict({"base": "scenes/tiny.yaml", "seeds": seeds}, path=camp_dir / "c.yaml")
    assert time.monotonic() - t0 < 1.0
    f = camp_dir / "c.yaml"  # as a file it is over the size limit, refused before it is parsed
    f.write_text(BASE + f"seeds: {seeds}\n")
    t0 = time.monotonic()
    assert_refused(["campaign", "run", f], f"{f}: larger than {MAX_FILE_BYTES} bytes", capsys, watch=[tmp_path])
    assert time.monotonic() - t0 < 1.0


@pytest.mark.parametrize("kind", ["directory", "fifo", "dev-zero", "missing"])
def test_campaign_file_that_is_not_a_file(kind, camp_dir, tmp_path, capsys):
    path = {"directory": camp_dir / "c.yaml", "fifo": camp_dir / "c.yaml", "dev-zero": "/dev/zero",
            "missing": camp_dir / "missing.yaml"}[kind]
    if kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    fragment = {"directory": "not a regular file (a directory)", "fifo": "not a regular file (a FIFO)",
                "dev-zero": "not a regular file (a device)", "missing": "cannot read (No such file or directory)"}
    out = tmp_path / "out"
    # (the FIFO itself is not watched: reading it to snapshot it would block)
    assert_refused(["campaign", "run", path, "-o", out], f"{path}: {fragment[kind]}", capsys,
                   watch=[out, camp_dir / "scenes", camp_dir / "c.out"])


@pytest.mark.parametrize("kind", ["directory", "duplicate_key", "too_large"])
def test_bad_base_scene_file(kind, camp_dir, tmp_path, capsys):
    base = camp_dir / "scenes" / "b.yaml"
    if kind == "directory":
        base.mkdir()
        fragment = "not a regular file (a directory)"
    elif kind == "duplicate_key":
        base.write_text("grains: {count: 10}\nseed: 1\nseed: 2\n")
        fragment = "key 'seed' is given twice in one mapping (line 3)"
    else:
        base.write_text("grains: {count: 10}\n#" + "x" * MAX_FILE_BYTES + "\n")
        fragment = f"larger than {MAX_FILE_BYTES} bytes"
    f = camp_dir / "c.yaml"
    f.write_text("base: scenes/b.yaml\n")
    assert_refused(["campaign", "run", f, "-o", tmp_path / "out"], f"{base.resolve()}: {fragment}", capsys,
                   watch=[tmp_path])


@pytest.mark.parametrize("address", ["tcp://h:8786\n--preload evil", "tcp://h:8786;touch /tmp/silowf-pwned",
                                     "$(touch /tmp/silowf-pwned)"])
def test_scheduler_option_is_checked(address, write_campaign, tmp_path, capsys):
    f = write_campaign(BASE + "cluster: {queue: normal}\n")
    assert_refused(["campaign", "run", f, "--executor", "dask", "--scheduler", address, "--dry-run"],
                   "--scheduler: must be a Dask scheduler address", capsys, watch=[tmp_path])
