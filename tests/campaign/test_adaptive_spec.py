"""Adaptive repeats in the campaign file: expansion (floor and reserve, run count) and every bad value refused by
``silowf campaign run`` with exit status 2, one message naming the key and what is allowed, nothing written."""

from __future__ import annotations

import pytest

from silowf.campaign.spec import MAX_RUNS, load_campaign

from camphelp import refuse_campaign

BASE = "base: scenes/tiny.yaml\n"
GOOD = "{min: 3, max: 8, until_ci_halfwidth: 0.05}"


def test_adaptive_cases_plan_their_floor_and_reserve_the_rest(write_campaign):
    c = load_campaign(write_campaign(BASE + "grid: {grains.count: [100, 120]}\n"
                                     f"repeats: {GOOD}\n"
                                     "overrides: [{where: {grains.count: 120}, repeats: 2}]\n"))
    assert c.n_cases == 2 and len(c.adaptive) == 1
    adaptive_case = next(iter(c.adaptive))
    floor = [r for r in c.runs if r.case_id == adaptive_case]
    assert [r.seed for r in floor] == [1001, 1002, 1003] and [r.repeat for r in floor] == [0, 1, 2]
    assert [r.seed for r in c.reserve] == list(range(1004, 1009)) and {r.case_id for r in c.reserve} == {adaptive_case}
    assert [r.seed for r in c.runs if r.case_id != adaptive_case] == [1001, 1002]  # the override's fixed count
    rule = c.adaptive[adaptive_case]
    assert (rule.min, rule.max, rule.until_ci_halfwidth, rule.step) == (3, 8, 0.05, 1)
    # a run's identity does not depend on how its seed was asked for
    fixed = load_campaign(write_campaign(BASE + "set: {grains.count: 100}\nrepeats: 8\n", name="fixed.yaml"))
    assert [r.run_id for r in fixed.runs] == [r.run_id for r in sorted(floor + c.reserve, key=lambda r: r.repeat)]


def test_sweep_selection_keeps_the_reserve_of_the_selected_sweeps(write_campaign):
    c = load_campaign(write_campaign(BASE + "sweeps:\n"
                                     f"  - {{name: a, repeats: {GOOD}}}\n"
                                     "  - {name: b, set: {grains.count: 90}, repeats: {min: 2, max: 4, "
                                     "until_ci_halfwidth: 0.1, step: 2}}\n"))
    assert len(c.reserve) == 5 + 2
    b = c.select_sweeps(["b"])
    assert [r.seed for r in b.runs] == [1001, 1002] and [r.seed for r in b.reserve] == [1003, 1004]


# name → (campaign file text, fragment of the one message line)
BAD = {
    "min_1": (BASE + "repeats: {min: 1, max: 8, until_ci_halfwidth: 0.05}\n",
              "repeats: min: must be within 2–1000 (got 1; the confidence interval needs two seeds)"),
    "max_below_min": (BASE + "repeats: {min: 5, max: 4, until_ci_halfwidth: 0.05}\n",
                      "repeats: max: must be within min–1000, i.e. 5–1000 (got 4)"),
    "max_too_big": (BASE + "sweeps: [{repeats: {min: 3, max: 5000, until_ci_halfwidth: 0.05}}]\n",
                    "sweeps[0]: repeats: max: must be within min–1000, i.e. 3–1000 (got 5000)"),
    "step_0": (BASE + "repeats: {min: 3, max: 8, until_ci_halfwidth: 0.05, step: 0}\n",
               "repeats: step: must be within 1–1000 (got 0)"),
    "halfwidth_0": (BASE + "repeats: {min: 3, max: 8, until_ci_halfwidth: 0}\n",
                    "repeats.until_ci_halfwidth: must be finite and within (0, 10] (got 0"),
    "halfwidth_inf": (BASE + "repeats: {min: 3, max: 8, until_ci_halfwidth: .inf}\n",
                      "repeats.until_ci_halfwidth: must be finite and within (0, 10] (got inf)"),
    "halfwidth_true": (BASE + "repeats: {min: 3, max: 8, until_ci_halfwidth: true}\n",
                       "repeats.until_ci_halfwidth: must be a number within (0, 10], not a boolean"),
    "halfwidth_missing": (BASE + "repeats: {min: 3, max: 8}\n", "repeats.until_ci_halfwidth: Field required"),
    "min_float": (BASE + "repeats: {min: 2.5, max: 8, until_ci_halfwidth: 0.05}\n",
                  "repeats.min: Input should be a valid integer (got 2.5)"),
    "unknown_key": (BASE + "repeats: {min: 3, max: 8, until_ci_halfwith: 0.05}\n",
                    "repeats.until_ci_halfwith: unknown key; did you mean 'until_ci_halfwidth'? (allowed: max, min, "
                    "step, until_ci_halfwidth)"),
    "override_unknown_key": (BASE + "overrides: [{where: {seed: 1001}, repeats: {min: 3, max: 8, "
                             "until_ci_halfwidth: 0.05, stpe: 2}}]\n",
                             "overrides.0.repeats.stpe: unknown key; did you mean 'step'?"),
    "block_with_seeds": (BASE + f"sweeps: [{{repeats: {GOOD}, seeds: [1, 2, 3]}}]\n",
                         "sweeps[0]: give either 'repeats' or 'seeds', not both"),
    "top_seeds_block_adaptive": (BASE + f"seeds: [5, 6, 7]\nsweeps: [{{name: a, repeats: {GOOD}}}]\n",
                                 "case 0 (a): adaptive repeats take the seeds seed, seed + 1, …; give no 'seeds'"),
    "override_with_seeds": (BASE + f"overrides: [{{where: {{seed: 1001}}, repeats: {GOOD}, seeds: [4, 5]}}]\n",
                            "adaptive repeats take the seeds seed, seed + 1, …; give no 'seeds'"),
    "cap_counts_towards_max_runs": (BASE + "grid: {contact.friction: [" +
                                    ", ".join(f"{0.1 + i * 1e-3:.3f}" for i in range(200)) + "]}\n"
                                    "repeats: {min: 3, max: 1000, until_ci_halfwidth: 0.05}\n",
                                    f"come to at least 200000 runs; at most {MAX_RUNS} runs"),
}


@pytest.mark.bad_input
@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_adaptive_repeats(name, camp_dir, tmp_path, capsys):
    for flags in ((), ("--dry-run",)):
        refuse_campaign(*BAD[name], camp_dir, tmp_path, capsys, *flags)
