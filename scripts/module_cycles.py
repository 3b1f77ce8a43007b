"""Lists import cycles between the modules of each library crate of the workspace.

A module's imports are the `crate::a::b` and `super::x` paths in its code (comments and the
`#[cfg(test)] mod tests` block left out), each resolved to the longest module path that exists.
A module importing its own parent or child does not count. Prints every cycle found and the
count; exits 1 if there is any.  Usage: python3 scripts/module_cycles.py (from the repository root).
"""

import glob
import os
import re
import sys

CRATES = ["data", "synth", "ingest", "labels", "kernels", "model", "train", "export", "map"]


def modules(root):
    found = {}
    for path in glob.glob(f"{root}/**/*.rs", recursive=True):
        parts = os.path.relpath(path, root)[:-3].split("/")
        is_dir_module = parts[-1] in ("lib", "mod")
        if is_dir_module:
            parts = parts[:-1]
        code = re.split(r"#\[cfg\(test\)\]\s*mod tests", open(path).read())[0]
        code = "\n".join(l for l in code.split("\n") if not l.strip().startswith("//"))
        imports = {tuple(m.group(1).split("::")) for m in re.finditer(r"crate::([a-z_0-9]+(?:::[a-z_0-9]+)*)", code)}
        parent = parts if is_dir_module else parts[:-1]
        imports |= {tuple(parent[:-1] if is_dir_module else parent) + (m.group(1),) for m in re.finditer(r"super::([a-z_0-9]+)", code)}
        found["::".join(parts) or "crate"] = imports
    return found


def edges(found):
    names = set(found)
    out = {}
    for name, imports in found.items():
        targets = set()
        for path in imports:
            for k in range(len(path), 0, -1):
                candidate = "::".join(path[:k])
                if candidate in names:
                    related = candidate == name or name.startswith(candidate + "::") or candidate.startswith(name + "::")
                    if not related:
                        targets.add(candidate)
                    break
        out[name] = targets
    return out


def cycles(graph):
    seen, stack, on_stack, found = set(), [], set(), []

    def visit(u):
        seen.add(u)
        stack.append(u)
        on_stack.add(u)
        for v in sorted(graph[u]):
            if v in on_stack:
                found.append(stack[stack.index(v):] + [v])
            elif v not in seen:
                visit(v)
        stack.pop()
        on_stack.discard(u)

    for name in sorted(graph):
        if name not in seen:
            visit(name)
    return found


total = 0
for crate in CRATES:
    for cycle in cycles(edges(modules(f"{crate}/src"))):
        print(crate, " -> ".join(cycle))
        total += 1
print(f"{total} import cycles")
sys.exit(1 if total else 0)
