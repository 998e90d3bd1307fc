#!/usr/bin/env python3
"""Code size of the firmware's control step (`ControlLoop::tick` and everything it calls,
transitively) and of the whole image, from the ELF: llvm-nm for symbol sizes, llvm-objdump
for the call graph (bl and tail-call branches). Usage: code-size.py ELF"""
import re, subprocess, sys

elf = sys.argv[1]
nm = subprocess.run(["llvm-nm", "--print-size", "-C", elf], capture_output=True, text=True, check=True).stdout
size = {}
for line in nm.splitlines():
    w = line.split(None, 3)
    if len(w) == 4 and w[2] in "tTwW":
        size[int(w[0], 16) & ~1] = (int(w[1], 16), w[3])
dis = subprocess.run(["llvm-objdump", "-d", "--no-show-raw-insn", elf], capture_output=True, text=True, check=True).stdout
calls, fn = {}, None
for line in dis.splitlines():
    m = re.match(r"^([0-9a-f]+) <(.*)>:$", line)
    if m:
        a = int(m.group(1), 16)
        fn = a if a in size else fn
        calls.setdefault(fn, set())
        continue
    m = re.search(r"\t(bl|b\.w|b)\t0x([0-9a-f]+) <", line)
    if m and fn is not None:
        t = int(m.group(2), 16)
        if t in size and t != fn:
            calls[fn].add(t)
roots = [a for a, (_, n) in size.items() if "ControlLoop" in n and "tick" in n]
if not roots:
    sys.exit("no ControlLoop::tick symbol (is it #[inline(never)]?)")
seen, todo = set(), list(roots)
while todo:
    a = todo.pop()
    if a in seen:
        continue
    seen.add(a)
    todo.extend(calls.get(a, ()))
total = 0
for a in sorted(seen, key=lambda a: -size[a][0]):
    s, n = size[a]
    total += s
    print(f"{s:6d}  {re.sub(r'::h[0-9a-f]{16}$', '', n)}")
print(f"{total:6d}  control step in all (tick and its callees)")
