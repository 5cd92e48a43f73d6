"""Print the longest functions of the library and the benchmarks (lines from ``def`` to the end).

Usage: ``python .ci/function_lengths.py [N]`` prints the N longest (default 10); the limit
itself is enforced by ``tests/test_architecture.py::test_no_function_is_longer_than_the_limit``.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def lengths():
    """(lines, "path:line name") for every function in sphcourse/ and benchmarks/."""
    paths = sorted(p for folder in ("sphcourse", "benchmarks") for p in (ROOT / folder).rglob("*.py")
                   if "__pycache__" not in p.parts)
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                start = node.decorator_list[0].lineno if node.decorator_list else node.lineno
                yield node.end_lineno - start + 1, f"{path.relative_to(ROOT)}:{node.lineno} {node.name}"


def main(argv):
    n = int(argv[1]) if len(argv) > 1 else 10
    rows = sorted(lengths(), reverse=True)
    print(f"{len(rows)} functions; the {n} longest (lines, docstring included):")
    for length, where in rows[:n]:
        print(f"  {length:4d}  {where}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
