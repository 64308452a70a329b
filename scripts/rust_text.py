"""Reading Rust source as text for the repository's checks (module_graph.py, size_limits.py):
comments, strings and char literals blanked with their newlines kept, so braces and paths can be
counted and matched without a parser."""
import re


def strip(src):
    """`src` with comments, strings and char literals blanked, newlines kept."""
    out=list(src); i=0; n=len(src)
    def blank(a,b):
        for k in range(a,b):
            if out[k]!='\n': out[k]=' '
    while i<n:
        c=src[i]
        if src.startswith('//',i):
            j=src.find('\n',i); j=n if j<0 else j; blank(i,j); i=j; continue
        if src.startswith('/*',i):
            d=0; j=i
            while j<n:
                if src.startswith('/*',j): d+=1; j+=2
                elif src.startswith('*/',j):
                    d-=1; j+=2
                    if d==0: break
                else: j+=1
            blank(i,j); i=j; continue
        m=re.match(r'b?r(#*)"',src[i:i+10])
        if m and (i==0 or not (src[i-1].isalnum() or src[i-1]=='_')):
            hashes=m.group(1); end='"'+hashes
            j=src.find(end,i+m.end()); j=n if j<0 else j+len(end)
            blank(i,j); i=j; continue
        if c=='"' or (c=='b' and src.startswith('b"',i) and (i==0 or not (src[i-1].isalnum() or src[i-1]=='_'))):
            j=i+(2 if c=='b' else 1)
            while j<n and src[j]!='"':
                j+= 2 if src[j]=='\\' else 1
            blank(i,j+1); i=j+1; continue
        if c=="'":
            m=re.match(r"'(\\u\{[0-9a-fA-F]+\}|\\x[0-9a-fA-F]{2}|\\.|[^\\'\n])'",src[i:i+14])
            if m: blank(i,i+m.end()); i+=m.end(); continue
        i+=1
    return ''.join(out)

def match_brace(s,i):
    """The index of the brace closing the one at `i` (the end of `s` when none does)."""
    d=0
    for j in range(i,len(s)):
        if s[j]=='{': d+=1
        elif s[j]=='}':
            d-=1
            if d==0: return j
    return len(s)
