"""Campaign files: expansion (grid, zip, cases, repeats, overrides, exclude, sweeps) and validation errors."""

from __future__ import annotations

import os
import textwrap

import pytest

from silowf.campaign.spec import load_campaign
from silowf.errors import InputError

from camphelp import run_cli


def test_grid_zip_cases_repeats_expand_as_a_product(write_campaign):
    p = write_campaign("""
        base: scenes/tiny.yaml
        grid:
          silo.orifice_diameter: ["4 d*", "5 d*", "6 d*"]
        zip:
          grains.shape: [sphere, rod]
          grains.aspect_ratio: [1, 2]
        cases:
          - {contact.friction: 0.3}
          - {contact.friction: 0.5}
        repeats: 2
        set:
          grains.count: 80
    """)
    c = load_campaign(p)
    assert c.n_cases == 3 * 2 * 2 and len(c.runs) == 24
    assert c.param_keys == ["contact.friction", "grains.shape", "grains.aspect_ratio", "silo.orifice_diameter"]
    assert len({r.run_id for r in c.runs}) == 24
    # repeats: distinct seeds base seed + k, same case id
    by_case = {}
    for r in c.runs:
        by_case.setdefault(r.case_id, []).append(r)
        assert r.scene.grains.count == 80
    assert len(by_case) == 12
    for runs in by_case.values():
        assert sorted(r.seed for r in runs) == [1001, 1002]
        assert len({r.run_id for r in runs}) == 2
    rods = [r for r in c.runs if r.params["grains.shape"] == "rod"]
    assert all(r.derived["L_over_d"] == pytest.approx(2.0) for r in rods)
    assert sorted({round(r.derived["D_over_d_star"], 9) for r in c.runs if r.params["grains.shape"] == "sphere"}) \
        == [4.0, 5.0, 6.0]


def test_overrides_exclude_seeds_and_sweep_blocks(write_campaign):
    p = write_campaign("""
        base: scenes/tiny.yaml
        sweeps:
          - grid: {grains.aspect_ratio: [1, 3], silo.orifice_diameter: ["5 d*", "6 d*"]}
            set: {grains.shape: rod, grains.spheres_per_rod: 3}
          - name: wide
            set: {silo.diameter: 12 d*, grains.shape: sphere}
            grid: {silo.orifice_diameter: ["6 d*"]}
            seeds: [7, 8, 9]
        overrides:
          - where: {grains.aspect_ratio: 1}
            set: {grains.shape: sphere}
            repeats: 2
        exclude:
          - {grains.aspect_ratio: 3, silo.orifice_diameter: "6 d*"}
    """)
    c = load_campaign(p)
    # block 1: 4 cases − 1 excluded = 3; L/d = 1 cases have 2 repeats → 2 + 2 + 1 = 5 runs; block 2: 3 seeds
    assert c.n_cases == 4 and len(c.runs) == 8
    wide = [r for r in c.runs if r.label.startswith("wide")]
    assert sorted(r.seed for r in wide) == [7, 8, 9]
    assert all(r.scene.silo.diameter.value == 12 for r in wide)
    spheres = [r for r in c.runs if r.params.get("grains.aspect_ratio") == 1]
    assert len(spheres) == 4 and all(r.scene.grains.shape == "sphere" for r in spheres)
    assert not [r for r in c.runs if r.params.get("grains.aspect_ratio") == 3
                and r.params["silo.orifice_diameter"] == "6 d*"]


def test_null_removes_a_key_and_duplicates_merge(write_campaign):
    p = write_campaign("""
        base: scenes/tiny.yaml
        grid:
          silo.orifice_diameter: ["5 d*", "5.0 d*", 0.012, "6 d*"]   # 5 d* = 12 mm for these spheres
          silo.height: [null]
    """)
    c = load_campaign(p)
    assert len(c.runs) == 2 and c.duplicates == 2
    assert c.runs[0].scene.silo.height is None


def test_inline_base(write_campaign):
    p = write_campaign("""
        base: {grains: {count: 50}, silo: {diameter: 9 d*, orifice_diameter: 5 d*}}
        repeats: 3
    """)
    c = load_campaign(p)
    assert len(c.runs) == 3 and [r.seed for r in c.runs] == [12345, 12346, 12347]


@pytest.mark.parametrize("text, expected", [
    ("base: scenes/tiny.yaml\ngrid: {silo.orifce_diameter: ['5 d*']}\n",
     "unknown scene key 'silo.orifce_diameter'.*did you mean 'silo.orifice_diameter'"),
    ("base: scenes/tiny.yaml\ngrid: {silo.orifice_diameter: ['5 d*']}\nrepeat: 2\n",
     "repeat: unknown key; did you mean 'repeats'"),
    ("base: scenes/tiny.yaml\nexecutor: {kind: locl}\n", "executor.kind: 'locl' is not allowed"),
    ("base: scenes/tiny.yaml\nexecutor: {max_paralel: 2}\n", "did you mean 'max_parallel'"),
    ("base: scenes/tiny.yaml\ncluster: {cores: 4, walltime: 'soon'}\n", "cluster.walltime"),
    ("base: scenes/tiny.yaml\nzip: {silo.orifice_diameter: ['5 d*', '6 d*'], contact.friction: [0.3]}\n",
     "zip: the lists must have the same length"),
    ("base: scenes/tiny.yaml\ngrid: {contact.friction: []}\n", "empty list"),
    ("base: scenes/tiny.yaml\ngrid: {name: [a, b]}\n", "'name' is set by the campaign"),
    ("base: scenes/tiny.yaml\nrepeats: 0\n", "repeats: must be within"),
    ("base: scenes/tiny.yaml\nseeds: [3, 3]\n", "seeds: must be distinct"),
    ("base: scenes/tiny.yaml\ngrid: {grains.count: [10]}\nsweeps: [{grid: {grains.count: [20]}}]\n",
     "either 'sweeps'"),
    ("base: ../outside.yaml\n", "may not contain '..'"),
    ("base: /etc/passwd\n", "must be a path relative"),
    ("base: scenes/missing.yaml\n", "no such scene file"),
    ("base: scenes/tiny.yaml\nset: {grains.colour: red}\n", "unknown scene key 'grains.colour'"),
    ("base: &a {grains: {count: 5}}\nset: *a\n", "aliases"),
    ("- just\n- a list\n", "top level must be a mapping"),
])
def test_bad_files_name_the_key(write_campaign, text, expected):
    p = write_campaign(text)
    with pytest.raises(InputError, match=expected):
        load_campaign(p)


def test_symlinked_base_outside_the_tree_is_refused(write_campaign, camp_dir, tmp_path):
    outside = tmp_path / "elsewhere.yaml"
    outside.write_text("grains: {count: 5}\n")
    os.symlink(outside, camp_dir / "scenes" / "link.yaml")
    p = write_campaign("base: scenes/link.yaml\n")
    with pytest.raises(InputError, match="outside"):
        load_campaign(p)


def test_every_case_validated_before_any_run_and_errors_name_the_case(write_campaign, camp_dir):
    p = write_campaign("""
        base: scenes/tiny.yaml
        grid:
          silo.orifice_diameter: ["5 d*", "0.5 d*", "20 d*"]
    """)
    with pytest.raises(InputError) as e:
        load_campaign(p)
    msg = str(e.value)
    assert "2 invalid cases" in msg and "nothing was run" in msg
    assert "case 1 (orifice_diameter=0.5 d*" in msg and "case 2 (orifice_diameter=20 d*" in msg
    assert "silo.orifice_diameter: must be" in msg
    # CLI: exit status 2, message on stderr, nothing written
    r = run_cli(["campaign", "run", p, "--runner", "fakerun:run_one"])
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("silowf: error:") and "case 1" in r.stderr
    assert not (camp_dir / "c.out").exists()


@pytest.mark.slow
def test_cli_bad_input_exit_status_2(write_campaign, tmp_path):
    p = write_campaign("base: scenes/tiny.yaml\ngrid: {silo.orifce_diameter: ['5 d*']}\n")
    for args in (["campaign", "run", p], ["campaign", "status", p], ["campaign", "report", p],
                 ["campaign", "run", tmp_path / "nope.yaml"]):
        r = run_cli(args)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert "silowf: error:" in r.stderr
    ok = write_campaign("base: scenes/tiny.yaml\n", name="ok.yaml")
    r = run_cli(["campaign", "run", ok, "--scheduler", "tcp://x:1"])
    assert r.returncode == 2 and "--scheduler" in r.stderr
    # an OUT_ROOT that is some other non-empty folder is refused
    other = tmp_path / "other"
    other.mkdir()
    (other / "precious.txt").write_text("x")
    r = run_cli(["campaign", "run", ok, "-o", other, "--runner", "fakerun:run_one"])
    assert r.returncode == 2 and "not a campaign's output" in r.stderr
    assert sorted(p.name for p in other.iterdir()) == ["precious.txt"]


def test_shipped_campaigns_validate():
    from camphelp import ROOT
    for name in ("ci", "demo", "paper-scaled", "paper"):
        c = load_campaign(ROOT / "campaigns" / f"{name}.yaml")
        assert c.runs, name


def test_batch_script_values_that_pass_the_strict_patterns(write_campaign):
    c = load_campaign(write_campaign("base: scenes/tiny.yaml\n" + textwrap.dedent("""\
        executor: {kind: dask, scheduler: "tcp://10.0.0.1:8786", hang_timeout_s: 600, wall_time_limit_s: 3600}
        cluster:
          kind: pbs
          cores: 32
          memory: 96 GB
          walltime: "2-04:00:00"
          queue: workq@pbs-server
          account: my_project-2
          job_script_prologue: ["module load openmpi", "source ~/silowf/.venv/bin/activate; cd $HOME"]
          job_extra_directives: ["-l select=1:ncpus=32:mem=96gb", "--exclusive", "--gres=gpu:1"]
          python: $HOME/.venv/bin/python3
          interface: ib0
          local_directory: ${TMPDIR}/dask
          log_directory: logs/dask
    """)))
    assert c.cluster.queue == "workq@pbs-server" and c.cluster.local_directory == "${TMPDIR}/dask"
    pytest.importorskip("dask_jobqueue")
    from silowf.campaign.executors import job_script

    script = job_script(c.cluster, 1, "tcp://10.0.0.1:8786")
    assert "#PBS -q workq@pbs-server" in script and "#PBS --exclusive" in script
