#!/usr/bin/env python3
"""Size and shape of the code, crate by crate: the figures ARCHITECTURE.md's
rules are about (functions over 80 lines, files over 600, `Result<_, String>`,
service names outside bus-schemas).

    scripts/code-stats.py            # the table
    scripts/code-stats.py --list     # and every long function and file
    scripts/code-stats.py --check    # exit 1 when a rule is broken

Test code (tests/ folders, `#[cfg(test)] mod` blocks, the `tests` crate) is
counted in lines but not held to the rules.
"""

import argparse
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAX_FN = 80
MAX_FILE = 600
FN_RE = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+|async\s+|unsafe\s+|extern\s+\"C\"\s+)*fn\s+(\w+)")
STRING_RESULT_RE = re.compile(r"Result<(?:[^;{}=\[]|\[[^\]]*\])*?,\s*String\s*>")
SERVICE_RE = re.compile(r"\"lsmdp/")


def crates():
    """(name, folder) of every crate: the workspace members and fuzz."""
    text = open(os.path.join(ROOT, "Cargo.toml")).read()
    members = re.search(r"members\s*=\s*\[([^\]]*)\]", text).group(1)
    names = re.findall(r"\"([^\"]+)\"", members)
    return [(n, os.path.join(ROOT, n)) for n in names] + [("fuzz", os.path.join(ROOT, "fuzz"))]


def rust_files(folder):
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = [d for d in dirnames if d not in ("target", "corpus", "artifacts")]
        for f in sorted(filenames):
            if f.endswith(".rs"):
                yield os.path.join(dirpath, f)


def code_only(text):
    """The text with comments, strings and chars blanked (newlines kept), so
    braces can be counted."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "r" and re.match(r"r#*\"", text[i:i + 10]) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            hashes = re.match(r"r(#*)\"", text[i:]).group(1)
            end = "\"" + hashes
            j = text.find(end, i + 2 + len(hashes))
            j = n if j < 0 else j + len(end)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "\"":
            j = i + 1
            while j < n and text[j] != "\"":
                j += 2 if text[j] == "\\" else 1
            j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "'":
            m = re.match(r"'(\\.[^']*|[^\\'])'", text[i:i + 12])
            if m:
                out.append(" " * len(m.group(0)))
                i += len(m.group(0))
            else:  # a lifetime
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def block_end(code, start):
    """The index just after the brace block opening at `start`."""
    depth = 0
    for j in range(start, len(code)):
        if code[j] == "{":
            depth += 1
        elif code[j] == "}":
            depth -= 1
            if depth == 0:
                return j + 1
    return len(code)


def test_spans(code):
    """Character spans of `#[cfg(test)] mod ... { }` blocks."""
    spans = []
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(pub\s+)?mod\s+\w+\s*\{", code):
        spans.append((m.start(), block_end(code, m.end() - 1)))
    return spans


def long_functions(code):
    """(name, first line, lines) of every non-test function over MAX_FN lines."""
    spans = test_spans(code)
    lines = code.split("\n")
    offsets = [0]
    for line in lines:
        offsets.append(offsets[-1] + len(line) + 1)
    found = []
    for number, line in enumerate(lines):
        m = FN_RE.match(line)
        if not m:
            continue
        at = offsets[number]
        if any(a <= at < b for a, b in spans):
            continue
        brace, semi = code.find("{", at), code.find(";", at)
        if brace < 0 or (0 <= semi < brace):
            continue
        end = block_end(code, brace)
        length = code.count("\n", at, end) + 1
        if length > MAX_FN:
            found.append((m.group(4), number + 1, length))
    return found


def is_test_file(path, crate):
    rel = os.path.relpath(path, ROOT)
    return crate == "tests" or "/tests/" in rel or "/benches/" in rel


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--list", action="store_true", help="list every long function and file")
    parser.add_argument("--check", action="store_true", help="exit 1 when a rule is broken")
    args = parser.parse_args()
    rows, listing = [], []
    totals = [0, 0, 0, 0, 0]
    for name, folder in crates():
        lines = long_fns = long_files = string_results = services = 0
        for path in rust_files(folder):
            text = open(path, encoding="utf-8").read()
            lines += text.count("\n")
            if is_test_file(path, name):
                continue
            code = code_only(text)
            spans = test_spans(code)
            live = "".join(code[i] if not any(a <= i < b for a, b in spans) else " " for i in range(len(code))) if spans else code
            live_text = "".join(text[i] if not any(a <= i < b for a, b in spans) else " " for i in range(len(text))) if spans else text
            rel = os.path.relpath(path, ROOT)
            for fn, at, length in long_functions(code):
                long_fns += 1
                listing.append(f"fn   {length:4} lines  {rel}:{at} {fn}")
            if text.count("\n") > MAX_FILE:
                long_files += 1
                listing.append(f"file {text.count(chr(10)):4} lines  {rel}")
            string_results += len(STRING_RESULT_RE.findall(live))
            if name != "bus-schemas":
                services += len(SERVICE_RE.findall(live_text))
        rows.append((name, lines, long_fns, long_files, string_results, services))
        for k, v in enumerate((lines, long_fns, long_files, string_results, services)):
            totals[k] += v
    head = ("crate", "lines", f"fns > {MAX_FN}", f"files > {MAX_FILE}", "Result<_, String>", "service literals")
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join(["---"] + ["---:"] * 5) + "|")
    for row in rows:
        print("| " + " | ".join(str(v) for v in row) + " |")
    print(f"| all {len(rows)} crates | " + " | ".join(str(v) for v in totals) + " |")
    if args.list:
        print()
        print("\n".join(sorted(listing)))
    if args.check and any(totals[1:]):
        sys.exit(1)


if __name__ == "__main__":
    main()
