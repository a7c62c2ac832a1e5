"""The package import graph: ``python -m bench.tools.import_graph`` (docs/architecture.md quotes it).

For each package, the project packages it imports at module level, and, apart, those it imports only
inside functions; it also names any module outside ``flows/`` that imports Prefect.
"""
from __future__ import annotations

import ast
import collections
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("warehouse", "priors", "estimator", "perception", "navigation", "evaluation", "reports",
            "annotation", "demo_data", "flows")


def graph() -> tuple[dict[str, set[str]], dict[str, set[str]], list[str]]:
    top, inner, prefect = collections.defaultdict(set), collections.defaultdict(set), []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    head = name.split(".")[0]
                    if head in PACKAGES and head != package:
                        (top if node.col_offset == 0 else inner)[package].add(head)
                    if head == "prefect" and package != "flows":
                        prefect.append(str(path.relative_to(ROOT)))
    return top, inner, prefect


def main() -> None:
    top, inner, prefect = graph()
    for package in PACKAGES:
        if (ROOT / package).is_dir():
            only_inside = sorted(inner[package] - top[package])
            print(f"{package:11s} -> {', '.join(sorted(top[package])) or '(none)'}"
                  + (f"   (inside functions only: {', '.join(only_inside)})" if only_inside else ""))
    print("Prefect outside flows/:", ", ".join(prefect) or "none")


if __name__ == "__main__":
    main()
