#!/usr/bin/env python3
"""Size limits outside tests (docs/architecture.md): no file over 900 lines, no function over 120.

    python3 scripts/size_limits.py           # exit 1, naming each file and function over its limit
    python3 scripts/size_limits.py --top 10  # the longest files and functions, whatever their size

Test code (tests.rs files, files under tests/, `#[cfg(test)] mod … { }` blocks) does not count. A
function's length is from its `fn` line to its closing brace, found by counting braces in the text
with comments and strings blanked (scripts/module_graph.py's reading). `make test` runs it.
"""
import argparse, os, re, sys, importlib.util

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
FILE_LIMIT, FN_LIMIT = 900, 120
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--top", type=int, default=0, help="print the N longest files and functions")
args = ap.parse_args()

def strip(src):
    """Comments, strings and char literals blanked, newlines kept."""
    out = list(src); i = 0; n = len(src)
    def blank(a, b):
        for k in range(a, min(b, n)):
            if out[k] != '\n': out[k] = ' '
    while i < n:
        if src.startswith('//', i):
            j = src.find('\n', i); j = n if j < 0 else j; blank(i, j); i = j; continue
        if src.startswith('/*', i):
            d = 0; j = i
            while j < n:
                if src.startswith('/*', j): d += 1; j += 2
                elif src.startswith('*/', j):
                    d -= 1; j += 2
                    if d == 0: break
                else: j += 1
            blank(i, j); i = j; continue
        m = re.match(r'b?r(#*)"', src[i:i+10])
        if m and (i == 0 or not (src[i-1].isalnum() or src[i-1] == '_')):
            end = '"' + m.group(1); j = src.find(end, i + m.end()); j = n if j < 0 else j + len(end)
            blank(i, j); i = j; continue
        if src[i] == '"':
            j = i + 1
            while j < n and src[j] != '"': j += 2 if src[j] == '\\' else 1
            blank(i, j + 1); i = j + 1; continue
        if src[i] == "'":
            m = re.match(r"'(\\u\{[0-9a-fA-F]+\}|\\x[0-9a-fA-F]{2}|\\.|[^\\'\n])'", src[i:i+14])
            if m: blank(i, i + m.end()); i += m.end(); continue
        i += 1
    return ''.join(out)

def close(s, i):
    d = 0
    for j in range(i, len(s)):
        if s[j] == '{': d += 1
        elif s[j] == '}':
            d -= 1
            if d == 0: return j
    return len(s) - 1

def measure(path):
    s = strip(open(path, encoding='utf-8').read())
    tests = []
    for m in re.finditer(r'#\[cfg\(test\)\]\s*(?:#\[[^\]]*\]\s*)*(?:pub(?:\([^)]*\))?\s+)?mod\s+\w+\s*\{', s):
        b = s.index('{', m.end() - 1); tests.append((m.start(), close(s, b)))
    in_test = lambda off: any(a <= off <= b for a, b in tests)
    test_lines = sum(s.count('\n', a, b) + 1 for a, b in tests)
    lines = s.count('\n') + (0 if s.endswith('\n') else 1) - test_lines
    fns = []
    for m in re.finditer(r'\bfn\s+(\w+)[^;{]*\{', s):
        if in_test(m.start()): continue
        b = m.end() - 1
        fns.append((s.count('\n', m.start(), close(s, b)) + 1, m.group(1), s.count('\n', 0, m.start()) + 1))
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
