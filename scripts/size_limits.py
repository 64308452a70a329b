#!/usr/bin/env python3
"""Size limits outside tests (docs/architecture.md): no file over 900 lines, no function over 120.

    python3 scripts/size_limits.py           # exit 1, naming each file and function over its limit
    python3 scripts/size_limits.py --top 10  # the longest files and functions, whatever their size

Test code (tests.rs files, files under tests/, `#[cfg(test)] mod … { }` blocks) does not count. A
function's length is from its `fn` line to its closing brace, found by counting braces in the text
with comments and strings blanked (scripts/rust_text.py, as module_graph.py reads). `make test` runs it.
"""
import argparse, os, re, sys
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rust_text import match_brace, strip

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
FILE_LIMIT, FN_LIMIT = 900, 120
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--top", type=int, default=0, help="print the N longest files and functions")
args = ap.parse_args()

def measure(path):
    s = strip(open(path, encoding='utf-8').read())
    tests = []
    for m in re.finditer(r'#\[cfg\(test\)\]\s*(?:#\[[^\]]*\]\s*)*(?:pub(?:\([^)]*\))?\s+)?mod\s+\w+\s*\{', s):
        b = s.index('{', m.end() - 1); tests.append((m.start(), match_brace(s, b)))
    in_test = lambda off: any(a <= off <= b for a, b in tests)
    test_lines = sum(s.count('\n', a, b) + 1 for a, b in tests)
    lines = s.count('\n') + (0 if s.endswith('\n') else 1) - test_lines
    fns = []
    for m in re.finditer(r'\bfn\s+(\w+)[^;{]*\{', s):
        if in_test(m.start()): continue
        b = m.end() - 1
        fns.append((s.count('\n', m.start(), match_brace(s, b)) + 1, m.group(1), s.count('\n', 0, m.start()) + 1))
    return lines, fns

files, fns = [], []
for root in ['src', 'crates/core/src', 'screens/src']:
    for dp, _, names in os.walk(os.path.join(HERE, root)):
        for f in sorted(names):
            p = os.path.join(dp, f); rel = os.path.relpath(p, HERE)
            if not f.endswith('.rs') or f == 'tests.rs' or '/tests/' in rel: continue
            lines, found = measure(p)
            files.append((lines, rel)); fns += [(n, f"{rel}:{line} {name}") for n, name, line in found]
files.sort(reverse=True); fns.sort(reverse=True)
if args.top:
    print('\n'.join(f"{n:5} {p}" for n, p in files[:args.top])); print()
    print('\n'.join(f"{n:5} {p}" for n, p in fns[:args.top]))
over = [f"{p}: {n} lines outside tests (limit {FILE_LIMIT})" for n, p in files if n > FILE_LIMIT]
over += [f"{p}: {n} lines (limit {FN_LIMIT})" for n, p in fns if n > FN_LIMIT]
if over:
    print("over the size limits:\n  " + "\n  ".join(over), file=sys.stderr)
    sys.exit(1)
