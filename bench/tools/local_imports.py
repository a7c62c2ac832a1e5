"""Imports inside functions in the production packages: ``python -m bench.tools.local_imports [--json]``.

The rule (docs/architecture.md): an import inside a function stays only where it keeps a one-off
command from loading a heavy module, and the function says so once, with ``# lazy: <why>`` on one of
its import lines. Prints each such import (file:line, function, modules, ``lazy`` when its function
carries the marker), then the counts; ``--json`` prints the same as one object.
tests/test_local_imports.py fails on any function whose imports lack the marker.
"""
from __future__ import annotations

import argparse
import ast
import io
import json
import tokenize
from pathlib import Path

from bench.tools.import_graph import PACKAGES

ROOT = Path(__file__).resolve().parents[2]
MARKER = "# lazy:"


def _imports_in_functions(tree: ast.AST) -> list[tuple[str, ast.Import | ast.ImportFrom]]:
    """(qualified function name, import node) for every import whose innermost scope is a function."""
    found = []

    def visit(node: ast.AST, scope: tuple[str, ...], in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                visit(child, (*scope, child.name), True)
            elif isinstance(child, ast.ClassDef):
                visit(child, (*scope, child.name), False)
            else:
                if in_function and isinstance(child, (ast.Import, ast.ImportFrom)):
                    found.append((".".join(scope), child))
                visit(child, scope, in_function)

    visit(tree, (), False)
    return found


def local_imports(root: Path = ROOT, packages=PACKAGES) -> list[dict]:
    """One entry per import inside a function, in file and line order."""
    out = []
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            source = path.read_text(encoding="utf-8")
            found = _imports_in_functions(ast.parse(source))
            if not found:
                continue
            comments = {tok.start[0]: tok.string for tok in tokenize.generate_tokens(io.StringIO(source).readline)
                        if tok.type == tokenize.COMMENT}
            marked = {function for function, node in found
                      if any(comments.get(line, "").startswith(MARKER) for line in range(node.lineno, node.end_lineno + 1))}
            for function, node in found:
                modules = [a.name for a in node.names] if isinstance(node, ast.Import) else ["." * node.level + (node.module or "")]
                out.append({"file": str(path.relative_to(root)), "line": node.lineno, "function": function,
                            "modules": modules, "lazy": function in marked})
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.tools.local_imports")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    found = local_imports()
    counts = {"imports": len(found), "files": len({f["file"] for f in found}),
              "functions": len({(f["file"], f["function"]) for f in found}),
              "unmarked": sum(not f["lazy"] for f in found)}
    if args.json:
        print(json.dumps({"counts": counts, "imports": found}, indent=1))
        return
    for f in found:
        print(f"{f['file']}:{f['line']}  {f['function']}  {', '.join(f['modules'])}" + ("  lazy" if f["lazy"] else ""))
    print(f"{counts['imports']} imports inside {counts['functions']} functions in {counts['files']} files; "
          f"{counts['unmarked']} without '{MARKER}'")


if __name__ == "__main__":
    main()
