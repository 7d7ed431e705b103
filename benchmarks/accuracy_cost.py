#!/usr/bin/env python3
"""Accuracy–cost map (issue #7): a thin wrapper of ``silowf bench accuracy``.

    .venv/bin/python benchmarks/accuracy_cost.py --quick            # a few minutes
    .venv/bin/python benchmarks/accuracy_cost.py                    # the default study (< 2 h on 2 cores)
    .venv/bin/python benchmarks/accuracy_cost.py --dry-run          # its cost estimate only
    .venv/bin/python benchmarks/accuracy_cost.py --axes resolution,dt --budget 5%

Writes the table (CSV + Markdown), the Pareto figure and the recommendation into ``-o OUT``
(default ``runs/accuracy-default`` / ``runs/accuracy-quick``); method and results: docs/accuracy.md.
"""

import sys

from silowf.accuracy import main

if __name__ == "__main__":
    sys.exit(main())
