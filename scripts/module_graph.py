#!/usr/bin/env python3
"""The module graph between top-level modules of src/ and crates/core/src/, and its cycles (docs/architecture.md).

    python3 scripts/module_graph.py            # exit 1, naming each cycle's references, if there is one
    python3 scripts/module_graph.py --edges    # every edge A -> B with the items A uses of B

An edge A -> B is any `crate::B…` path (in `use` trees or inline) or `super::` path leaving A for B
in a file of A; `use crate::b;` followed by `b::item` counts as well. Comments and strings are
skipped, and so is test code (tests.rs files, #[cfg(test)] blocks) unless --tests. A regex
reading, not a compiler's: it does not see paths written only through method calls. `make test`
runs it, so a new cycle between layers fails the build with the lines that make it.

orthotact re-exports orthotact-core's modules at its root, so both crates' top-level modules
share one namespace here (`orthotact_core::session` is `session`); Cargo already keeps the core
from naming anything above it. `orthotact_screens` paths are edges to `screens`, which only
`app` may import: everything else hands the terminal domain data.
"""
import argparse, bisect, collections, os, re, sys
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rust_text import match_brace, strip

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
HERE=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
ap.add_argument("--src", action="append", help="a crate's src folder (default: src and crates/core/src)")
ap.add_argument("--edges", action="store_true", help="print every edge")
ap.add_argument("--lines", action="store_true", help="print the references of each cycle")
ap.add_argument("--tests", action="store_true", help="count test code too")
args = ap.parse_args()
ROOTS = [os.path.normpath(r) for r in (args.src or [os.path.join(HERE, "src"), os.path.join(HERE, "crates/core/src")])]
ROOT = ROOTS[0]
def root_of(path):
    return next(r for r in ROOTS if os.path.abspath(path).startswith(os.path.abspath(r)+os.sep))
def file_mod(path):
    rel=os.path.relpath(path,root_of(path))[:-3].split('/')
    if rel[-1]=='mod': rel=rel[:-1]
    if rel==['lib'] or rel==['main']: rel=[]
    return rel
files=[]
for r in ROOTS:
  for dp,dn,fn in os.walk(r):
    if os.path.relpath(dp,r).split(os.sep)[0]=='bin': continue  # binaries: a main each
    for f in fn:
        if f.endswith('.rs'): files.append(os.path.join(dp,f))
files.sort()
if not files:
    sys.exit(f'no .rs files under {ROOT}')
# test files: named tests.rs (declared via #[cfg(test)] mod tests;) or inside a tests dir
def is_test_file(p):
    return os.path.basename(p)=='tests.rs' or '/tests/' in '/'+os.path.relpath(p,root_of(p))
refs=[]  # (file,line,srcmod,abs_path list,kind,test)
modset=set()
for p in files:
    fm=file_mod(p)
    for k in range(1,len(fm)+1): modset.add(tuple(fm[:k]))
parsed={}
for p in files:
    raw=open(p,encoding='utf-8').read(); s=strip(raw)
    fm=file_mod(p)
    # inline mods
    mods=[]
    for m in re.finditer(r'\bmod\s+(\w+)\s*\{',s):
        b=s.index('{',m.start()); e=match_brace(s,b); mods.append((b,e,m.group(1)))
        modset.add(tuple(fm+[m.group(1)]))
    # cfg(test) regions
    tests=[]
    for m in re.finditer(r'#\[cfg\(test\)\]',s):
        j=m.end()
        # skip other attributes
        while True:
            mm=re.match(r'\s*#\[[^\]]*\]',s[j:])
            if mm: j+=mm.end()
            else: break
        sc=s.find(';',j); br=s.find('{',j)
        if br!=-1 and (sc==-1 or br<sc): tests.append((m.start(),match_brace(s,br)))
        else: tests.append((m.start(),sc))
    parsed[p]=(s,fm,mods,tests)
def modpath_at(fm,mods,off):
    enc=sorted([x for x in mods if x[0]<off<x[1]])
    return fm+[x[2] for x in enc]
def parse_tree(t, base):
    toks=[(m.group(0),base+m.start()) for m in re.finditer(r'::|\w+|\*|[{},]',t)]
    i=0
    def parse(i):
        prefix=[]
        while i<len(toks):
            tk,pos=toks[i]
            if tk=='{':
                i+=1; subs=[]
                while i<len(toks) and toks[i][0]!='}':
                    sub,i=parse(i); subs+=sub
                    if i<len(toks) and toks[i][0]==',': i+=1
                i+=1
                return [(prefix+x,pp) for x,pp in subs], i
            prefix.append(tk); lastpos=pos; i+=1
            if i<len(toks) and toks[i][0]=='as': i+=2
            if i<len(toks) and toks[i][0]=='::': i+=1; continue
            return [(prefix,lastpos)], i
        return ([(prefix,toks[i-1][1])] if prefix else []), i
    return parse(0)[0]
for p,(s,fm,mods,tests) in parsed.items():
    linestarts=[0]+[m.end() for m in re.finditer('\n',s)]
    import bisect
    line=lambda off: bisect.bisect_right(linestarts,off)
    istest=lambda off: is_test_file(p) or any(a<=off<=b for a,b in tests)
    used=[]
    for m in re.finditer(r'\buse\s+([^;]*);',s):
        for path,pos in parse_tree(m.group(1), m.start(1)):
            if not path: continue
            cur=modpath_at(fm,mods,m.start())
            if path[0] in ('crate','orthotact_core','orthotact'): ab=path[1:]
            elif path[0]=='orthotact_screens': ab=['screens']+path[1:]
            elif path[0]=='super':
                k=0; c=list(cur)
                while k<len(path) and path[k]=='super': c=c[:-1]; k+=1
                ab=c+path[k:]
            elif path[0]=='self': ab=cur+path[1:]
            else: continue
            if path[-1]=='self': ab=ab[:-1]
            refs.append(dict(file=os.path.relpath(p,HERE),line=line(pos),src=fm[0] if fm else '',cur=cur,path=ab,kind='use',test=istest(m.start()),raw='::'.join(path)))
        used.append((m.start(),m.end()))
    inuse=lambda off: any(a<=off<b for a,b in used)
    for m in re.finditer(r'(?<![\w$])((?:crate|super|orthotact_core|orthotact_screens)(?:\s*::\s*(?:super|\w+))+)',s):
        if inuse(m.start()): continue
        pre=s[max(0,m.start()-6):m.start()]
        path=[x.strip() for x in m.group(1).split('::')]
        cur=modpath_at(fm,mods,m.start())
        if path[0] in ('crate','orthotact_core'): ab=path[1:]
        elif path[0]=='orthotact_screens': ab=['screens']+path[1:]
        else:
            k=0;c=list(cur)
            while k<len(path) and path[k]=='super': c=c[:-1];k+=1
            ab=c+path[k:]
        refs.append(dict(file=os.path.relpath(p,HERE),line=line(m.start()),src=fm[0] if fm else '',cur=cur,path=ab,kind='inline',test=istest(m.start()),raw=m.group(1),vis=('in ' in pre)))
# via-module expansion
extra=[]
byfile=collections.defaultdict(list)
for x in refs: byfile[x['file']].append(x)
for p,(s,fm,mods_,tests) in parsed.items():
    rel=os.path.relpath(p,HERE)
    linestarts=[0]+[m.end() for m in re.finditer('\n',s)]
    import bisect
    usespans=[(m.start(),m.end()) for m in re.finditer(r'\buse\s+([^;]*);',s)]
    for x in byfile[rel]:
        if x['kind']!='use' or not x['path'] or tuple(x['path']) not in modset: continue
        if x['path'][0]==x['src']: continue
        alias=x['path'][-1]
        for m in re.finditer(r'(?<![\w:])'+alias+r'\s*::\s*(\w+(?:\s*::\s*\w+)*)',s):
            if any(a<=m.start()<b for a,b in usespans): continue
            tests_=is_test_file(p) or any(a<=m.start()<=b for a,b in tests)
            extra.append(dict(file=rel,line=bisect.bisect_right(linestarts,m.start()),src=x['src'],cur=x['cur'],path=x['path']+[t.strip() for t in m.group(1).split('::')],kind='via',test=tests_,raw=m.group(0)))
refs+=extra

incl_test = args.tests
E=collections.defaultdict(list)
for x in refs:
    p=list(x['path'])
    if p and p[0]=='toml_path': p=['config','toml_path!']
    x['p']=p
    if not p: continue
    if p[0]!=x['src'] and (incl_test or not x['test']):
        E[(x['src'],p[0])].append(x)
G=collections.defaultdict(set)
for a,b in E: G[a].add(b)
# tarjan
idx={};low={};st=[];on=set();sccs=[];c=[0]
def sc(v):
    idx[v]=low[v]=c[0];c[0]+=1;st.append(v);on.add(v)
    for w in G[v]:
        if w not in idx: sc(w);low[v]=min(low[v],low[w])
        elif w in on: low[v]=min(low[v],idx[w])
    if low[v]==idx[v]:
        comp=[]
        while True:
            w=st.pop();on.discard(w);comp.append(w)
            if w==v:break
        sccs.append(comp)
nodes=set(a for a,b in E)|set(b for a,b in E)
for v in sorted(nodes):
    if v not in idx: sc(v)
cycles=[sorted(s) for s in sccs if len(s)>1]
if args.edges:
  for (a,b),v in sorted(E.items()):
    items=collections.Counter('::'.join(x['p'][1:]) for x in v if x['kind']!='via' or True)
    print(f"{a} -> {b} [{len(v)}]: "+', '.join(f"{k}" + (f"×{c}" if c>1 else '') for k,c in sorted(items.items())))
if args.lines or cycles:
  comp=[s for s in sccs if len(s)>1]
  inscc={v:i for i,s in enumerate(comp) for v in s}
  for (a,b),v in sorted(E.items()):
    if a in inscc and inscc.get(b)==inscc[a]:
      print(f"== {a} -> {b} [{len(v)}]")
      for x in sorted(v,key=lambda x:(x['file'],x['line'])): print('   ',x['file']+':'+str(x['line']),x['kind'],'::'.join(x['p']))

# Only the console knows the terminal's view types (docs/architecture.md).
SCREENS_ALLOWED={'app'}
screens_users=sorted((a,v) for (a,b),v in E.items() if b=='screens' and a not in SCREENS_ALLOWED)
for a,v in screens_users:
    print(f"{a} imports the screens crate (only {', '.join(sorted(SCREENS_ALLOWED))} may):", file=sys.stderr)
    for x in sorted(v,key=lambda x:(x['file'],x['line'])): print('   ',x['file']+':'+str(x['line']),'::'.join(x['p']), file=sys.stderr)
if screens_users and not cycles:
    sys.exit(1)
if cycles:
    print("module cycles:", "; ".join(" <-> ".join(c) for c in cycles), file=sys.stderr)
    sys.exit(1)
