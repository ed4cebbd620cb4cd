"""Fail when a C++ area includes a header of an area it does not depend on.

The dependency graph is written once, in cpp/CMakeLists.txt (`hrc_area(NAME DEPS ...)`);
every area may use `common/`. An include "X/..." in cpp/AREA/ is allowed when X is AREA,
common, or an area AREA depends on directly or through its dependencies; and the graph
must be true: an area declared as a dependency that is never included is an error too.
And production never reaches the simulation or the experiments: an area that would run in a
real cell (PRODUCTION) may not depend, directly or through others, on one of NEVER.
    python3 scripts/check_includes.py        (exit 1 and one line per crossing)
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CPP = ROOT / "cpp"


#: The areas that run in a real cell, and those they must never reach: the simulated world,
#: the papers' experiments and the runs that wire either (docs: STYLE habit 13).
PRODUCTION = {"skt", "estimation", "learning", "selection", "robot", "planning", "bus", "model"}
PRODUCTION |= {"cell"}
NEVER = {"sim", "space", "world", "runs"}


def graph() -> dict[str, set[str]]:
    text = (CPP / "CMakeLists.txt").read_text()
    deps: dict[str, set[str]] = {}
    for name, body in re.findall(r"hrc_area\((\w+)(.*?)\)", text, flags=re.S):
        deps[name] = set(re.findall(r"hrc::(\w+)", body)) - {"lcmtypes"}
    for m in re.finditer(r"target_link_libraries\((\w+)\s+PRIVATE\s+([^)]*)\)", text):
        if m.group(1).endswith("_app"):
            deps["apps"] = set(re.findall(r"hrc::(\w+)", m.group(2)))
    return deps


def closure(deps: dict[str, set[str]], area: str) -> set[str]:
    seen, todo = set(), [area]
    while todo:
        for d in deps.get(todo.pop(), set()):
            if d not in seen:
                seen.add(d)
                todo.append(d)
    return seen


def main() -> int:
    deps = graph()
    areas = {p.name for p in CPP.iterdir() if p.is_dir()}
    bad = []
    for area in sorted(areas):
        allowed = closure(deps, area) | {area, "common"}
        used: set[str] = set()
        for f in sorted((CPP / area).glob("*.[hc]*")):
            for n, line in enumerate(f.read_text().splitlines(), 1):
                m = re.match(r'\s*#include\s+"(\w+)/', line)
                if not m or m.group(1) not in areas:
                    continue
                used.add(m.group(1))
                if m.group(1) not in allowed:
                    bad.append(
                        f"{f.relative_to(ROOT)}:{n}: includes {m.group(1)}/ but {area} does not "
                        f"depend on it; declare it in cpp/CMakeLists.txt or move the code"
                    )
        for d in sorted(deps.get(area, set()) - used):
            bad.append(
                f"cpp/CMakeLists.txt: {area} declares hrc::{d} but includes nothing of it; "
                "drop the edge (the graph must be the real one)"
            )
    for area in sorted(PRODUCTION & areas):
        for d in sorted(closure(deps, area) & NEVER):
            bad.append(
                f"cpp/CMakeLists.txt: production area {area} reaches {d}/, which a real cell "
                "never runs; move what it needs out of it (as the detour planner is in planning/)"
            )
    print("\n".join(bad) if bad else f"include graph: {len(areas)} areas, every include declared")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
