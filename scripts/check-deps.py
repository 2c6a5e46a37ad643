#!/usr/bin/env python3
"""The dependency rule of ARCHITECTURE.md, checked against what cargo resolves.

Each crate's direct dependencies, as `cargo tree` resolves the crate on its
own, may include another crate of ours, or one of the heavy externals below,
only where the crate's row in ARCHITECTURE.md's table ("may use") names it.
The offline experiment (`recognition`) must not reach the bus, a terminal
UI or a GPU at any depth. Exits 1 with one line per breach.
"""

import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WATCHED = ["iceoryx2", "ratatui", "wgpu", "zenoh", "tiny_http", "signal-hook"]
# Crates that must not reach these at any depth.
NEVER = {"recognition": ["iceoryx2", "ratatui", "signal-hook", "wgpu", "zenoh", "tiny_http", "bus-schemas"]}


def rows():
    """crate -> its "may use" cell, from ARCHITECTURE.md's crate table."""
    text = open(os.path.join(ROOT, "ARCHITECTURE.md"), encoding="utf-8").read()
    found = {}
    for line in text.splitlines():
        m = re.match(r"^\| `([\w/-]+)`[^|]*\|.*\|([^|]*)\|\s*$", line)
        if m:
            found[m.group(1)] = m.group(2)
    return found


def members():
    text = open(os.path.join(ROOT, "Cargo.toml"), encoding="utf-8").read()
    return re.findall(r"\"([^\"]+)\"", re.search(r"members\s*=\s*\[([^\]]*)\]", text).group(1))


def tree(crate, depth):
    out = subprocess.run(
        ["cargo", "tree", "-p", crate, "-e", "normal", "--prefix", "none", "-f", "{p}", "--locked"]
        + (["--depth", str(depth)] if depth is not None else []),
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout
    return {line.split()[0] for line in out.splitlines()[1:] if line.strip()}


def named(cell, name):
    return re.search(r"(?<![\w-])`?" + re.escape(name) + r"`?(?![\w-])", cell) is not None


def main():
    table = rows()
    ours = members()
    breaches = []
    for crate in ours:
        if crate == "tests":
            continue
        cell = table.get(crate)
        if cell is None:
            breaches.append(f"{crate}: no row in ARCHITECTURE.md's crate table")
            continue
        every_crate = "every crate" in cell
        for dep in sorted(tree(crate, 1)):
            if dep in ours or dep in WATCHED:
                allowed = named(cell, dep) or (every_crate and dep in ours and not re.search(r"but `" + re.escape(dep) + "`", cell))
                if not allowed:
                    breaches.append(f"{crate} uses {dep}, which its row in ARCHITECTURE.md does not allow")
        for dep in NEVER.get(crate, []):
            if dep in tree(crate, None):
                breaches.append(f"{crate} reaches {dep} (through its dependencies), which it must never")
    for line in breaches:
        print(f"check-deps: {line}")
    if breaches:
        sys.exit(1)
    print(f"check-deps: {len(ours) - 1} crates keep to ARCHITECTURE.md's table")


if __name__ == "__main__":
    main()
