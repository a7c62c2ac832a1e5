"""What the accident-type rules cost in DuckDB, pass by pass: ``python -m bench.tools.rule_passes
[--reports 100000] [--profile neiss-decoded]``.

Ingests resampled NEISS reports (``bench.workloads.neiss``) into a scratch warehouse, then times
on one DuckDB thread, over the stored narratives: each pattern rule's RE2 pass (with its
``unless``), each type's screen (``warehouse.ingest._screen``: the alternation of its regexes),
and the shared screen of all types but the most frequent one. CPU seconds, best of three, and
the share of narratives that each lets through. Prints one JSON object.
"""
from __future__ import annotations

import argparse
import json
import shutil
import time

from pathlib import Path

import duckdb

from bench.suites import scratch_dir
from bench.workloads import neiss
from warehouse.ingest import ingest_files
from warehouse.profiles import load_profile
SQL = Path(__file__).resolve().parent / "sql"


def read_sql(name: str) -> str:
    return (SQL / name).read_text(encoding="utf-8")


def _best(con: duckdb.DuckDBPyConnection, regex: str, flags: str, unless: str | None = None) -> dict:
    """``{cpu_s, share}``: best CPU seconds of three, and the share of narratives passing, of one pass."""
    times, share = [], 0.0
    query, params = read_sql("rule_pass.sql"), {"regex": regex, "flags": flags}
    if unless:
        query, params = read_sql("rule_pass_unless.sql"), dict(params, unless=unless, replace_flags="g" + flags)
    for _ in range(3):
        start = time.process_time()
        share = con.execute(query, params).fetchone()[0]
        times.append(time.process_time() - start)
    return {"cpu_s": round(min(times), 4), "share": round(share, 4)}


def _inline(rule) -> list[str]:
    flags = "" if rule.case_sensitive else "i"
    return [f"(?{flags}:{regex})" for regex in (rule.pattern, rule.unless) if regex]


def measure(reports: int, profile_name: str | None) -> dict:
    scratch = scratch_dir("rule-passes")
    try:
        source = neiss.seed(scratch)
        csv = neiss.resample(source, reports, scratch / "reports.csv")
        prof = load_profile(profile_name or source.profile)
        db = scratch / "w.duckdb"
        ingest_files(db, [csv], prof, codes=source.codes)
        con = duckdb.connect(str(db), read_only=True, config={"threads": 1})
        con.execute(read_sql("rule_pass_narratives.sql"))
        rules, screens = {}, {}
        by_type: dict[str, list[str]] = {}
        for rule in prof.rules:
            if rule.kind != "pattern" or tuple(rule.columns) != tuple(prof.text_columns[:1]):
                continue
            rules[rule.name] = _best(con, rule.pattern, "" if rule.case_sensitive else "i", rule.unless)
            by_type.setdefault(rule.type, []).extend(_inline(rule))
        for accident_type, regexes in by_type.items():
            screens[accident_type] = _best(con, "|".join(regexes), "")
        frequent = max(screens, key=lambda t: screens[t]["share"]) if screens else None
        rest = [r for t, regexes in by_type.items() if t != frequent for r in regexes]
        shared = _best(con, "|".join(rest), "") if rest else None
        con.close()
        return {"reports": reports, "profile": prof.name, "seed": source.origin,
                "rules": rules, "type_screens": screens,
                "shared_screen_without": frequent, "shared_screen": shared}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.tools.rule_passes", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reports", type=int, default=100_000)
    parser.add_argument("--profile", default=None, help="default: the seed's (neiss-decoded for the real sample)")
    args = parser.parse_args(argv)
    print(json.dumps(measure(args.reports, args.profile), indent=1).replace("\n   ", " ").replace("\n  }", " }"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
