"""The benchmark scripts' run specs: every ``--run`` of benchmarks/bench_issue23.sh parses
and loads as its processes would (a typo there costs hours of evaluation)."""

from __future__ import annotations

import os
import re
from pathlib import Path

from hsgnav.evaluation import check_run, parse_run

ROOT = Path(__file__).resolve().parents[1]


def test_every_run_of_bench_issue23_is_a_valid_run_spec():
    text = (ROOT / "benchmarks" / "bench_issue23.sh").read_text()
    text = text.replace("$h.", "planner.hsg.")
    table3 = re.findall(r'--run ([a-z0-9_]+=hsg[^\s"\\]*)', text)
    assert [s.split("=")[0] for s in table3] == [
        "hsg", "no_evidence", "h0", "no_zones", "uniform", "one_ru", "minilm"]
    curve = [f"l{level}h{horizon}=hsg:planner.hsg.levels={level},"
             f"planner.hsg.horizon={horizon}" for level in (1, 2) for horizon in range(6)]
    assert 'runs+=(--run "l${level}h${horizon}=hsg:planner.hsg.levels=$level,' \
        'planner.hsg.horizon=$horizon")' in text
    for spec in [*table3, *curve]:
        check_run(parse_run(spec, "realistic"), dict(os.environ))
