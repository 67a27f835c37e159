#!/usr/bin/env python3
"""Where a CPU solve spends its time inside Warp's kernels: `perf record` samples, mapped onto
the kernels' object code in Warp's cache.

Warp's CPU backend loads each module's object file (`<kernel cache>/<module>/*.o`) into
anonymous memory, so perf reports bare addresses. The code is loaded at a page-aligned base: for
each recently built module and each page base near the hot addresses, count how many of them are
instruction starts of the module's `.ltext` (objdump); the base where nearly all are is the one.
Then the hot instructions read directly off the disassembly (session 25 found the stencil's last
pass and the sphere tests this way; BENCHMARKS.md, "The point masses on the CPU, second pass").

    python3 tools/cpu_profile.py [--top 40] [--modules N] -- python3 my_solve.py
    python3 tools/cpu_profile.py --lines -- python3 my_solve.py   # by Python source line
    python3 tools/cpu_profile.py --data perf.data          # an existing recording

Prints the module, its base, the share of samples per 256-byte block of its code, and the
hottest instructions with their share. Needs `perf` and `objdump` (binutils).

`--lines` compiles the kernels of the recorded command with line tables (Warp's default CPU
flags plus clang's `-debug-info-kind=line-tables-only`, through a sitecustomize on PYTHONPATH:
the same machine code, built in its own kernel cache beside Warp's, `<cache>-line-tables`: Warp
names a CPU object by its target flags only, so the usual cache would hand back a build without
line tables) and names each sample's Python line: the
innermost generated-C++ frame of its inline chain (llvm-symbolizer), whose `<L n>` comment Warp
writes from the wp.func's source. Prints the share per wp.func (inclusive: its inlined callees
too) and per line (exclusive). Needs llvm-symbolizer too. Session 30 found the stencil's
branches this way (BENCHMARKS.md, "Where the CPU step's time goes, by source line")."""

import argparse
import collections
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile


def hot_addresses(data: str) -> list[tuple[float, int]]:
    """(percent, address) of the samples perf could not name (the JIT code), hottest first."""
    report = subprocess.run(["perf", "report", "-i", data, "--no-children", "--sort", "sym", "--stdio"],
                            capture_output=True, text=True, check=True).stdout
    hot = []
    for line in report.splitlines():
        m = re.match(r"\s*([0-9.]+)%\s+\[\.\]\s+0x([0-9a-f]+)\s*$", line)
        if m:
            hot.append((float(m.group(1)), int(m.group(2), 16)))
    return sorted(hot, reverse=True)


def disassembly(obj: str) -> dict[int, str]:
    text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", "-j", ".ltext", obj],
                          capture_output=True, text=True).stdout
    return {int(m.group(1), 16): m.group(2).split("<")[0].strip()
            for m in re.finditer(r"^\s+([0-9a-f]+):\s*(.*)$", text, re.M)}


def locate(hot, objects):
    """(matches, object, base, code) of the module and page base that explain the hot addresses:
    `objects` tried in order (newest first), stopping at one that explains nearly all of them."""
    top = [a for _, a in hot[:150]]
    best = (0, None, 0, {})
    for obj in objects:
        if best[0] >= 0.9 * len(top):
            break
        code = disassembly(obj)
        if not code:
            continue
        size = max(code)
        for base in {(a & ~0xFFF) - 0x1000 * k for a in top for k in range(size // 0x1000 + 1)}:
            matches = sum((a - base) in code for a in top if 0 <= a - base <= size)
            if matches > best[0]:
                best = (matches, obj, base, code)
    return best


LINE_TABLES = "-debug-info-kind=line-tables-only"


def line_table_cache(cache: str) -> str:
    """The kernel cache of line-table builds beside `cache`: Warp names a CPU object by the
    module's hash and its *target* flags only, so in the usual cache a module built without line
    tables would be loaded as it is."""
    return os.path.normpath(cache) + "-line-tables"


def with_line_tables(env: dict, cache: str) -> dict:
    """The environment of a recorded command whose Warp kernels carry line tables, built in
    `cache`: a sitecustomize (run by every Python at start-up) appends the flag to Warp's CPU
    flags."""
    site = tempfile.mkdtemp(prefix="cpu_profile_site_")
    with open(os.path.join(site, "sitecustomize.py"), "w") as f:
        f.write("import warp\n"
                f"warp.config.cpu_compiler_flags = (warp.config.cpu_compiler_flags or '') + ' {LINE_TABLES}'\n")
    env = dict(env)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (site, env.get("PYTHONPATH", "")) if p)
    env["WARP_CACHE_PATH"] = cache
    return env


def python_line(source: list[str], line: int) -> tuple[str, int, str]:
    """(wp.func, Python line, its text) of line `line` (1-based) of Warp's generated C++: the
    nearest `// ... <L n>` comment above it, in the function whose `// path.py:N` header is above
    that. ('?', 0, '') where the line is 0 (code the compiler made no line for) or unlabelled."""
    func, where = "?", None
    for i in range(min(line, len(source)) - 1, -1, -1):
        text = source[i]
        if where is None:
            m = re.search(r"//\s(.*\S)\s+<L (\d+)>", text)
            if m:
                where = (int(m.group(2)), m.group(1)[:80])
        m = re.match(r"^// (\S+\.py):(\d+)", text)
        if m:
            func = f"{os.path.basename(m.group(1))}:{m.group(2)}"
            break
    return (func, *(where or (0, "")))


def inline_chains(obj: str, offsets: list[int]) -> list[list[tuple[str, int]]]:
    """Per offset in `obj`'s .ltext, its inline chain innermost first: (file, line) per frame."""
    out = subprocess.run(["llvm-symbolizer", f"--obj={obj}", "--inlining", "--no-demangle"],
                         input="".join(f"{o:#x}\n" for o in offsets), capture_output=True, text=True,
                         check=True).stdout
    chains = []
    for block in out.strip().split("\n\n"):
        lines = block.strip().splitlines()
        frames = []
        for location in lines[1::2]:
            m = re.match(r"^(.*):(\d+):\d+$", location)
            if m:
                frames.append((m.group(1), int(m.group(2))))
        chains.append(frames)
    if len(chains) != len(offsets):
        sys.exit(f"cpu_profile: llvm-symbolizer answered {len(chains)} of {len(offsets)} addresses")
    return chains


def by_source_line(obj: str, inside: list[tuple[float, int]]) -> tuple[collections.Counter, collections.Counter]:
    """(inclusive % per wp.func, exclusive % per (wp.func, line, text)) of the samples `inside`
    (percent, offset): each sample goes to the innermost frame in the module's generated C++ (the
    source next to `obj`: the path in the line tables is Warp's temporary build folder)."""
    source_path = re.sub(r"(\.[a-z0-9]+)?\.o$", ".cpp", obj)
    if not os.path.exists(source_path):
        sys.exit(f"cpu_profile: {source_path} (the module's generated C++) is missing")
    with open(source_path) as f:
        source = f.read().splitlines()
    chains = inline_chains(obj, [o for _, o in inside])
    if not any(file.endswith(".cpp") for chain in chains for file, _ in chain):
        sys.exit(f"cpu_profile: {os.path.basename(obj)} has no line tables (record with --lines)")
    inclusive, exclusive = collections.Counter(), collections.Counter()
    for (p, _), chain in zip(inside, chains):
        frames = [python_line(source, line) for file, line in chain if file.endswith(".cpp")]
        exclusive[frames[0] if frames else ("?", 0, "")] += p
        for func in {f[0] for f in frames} or {"?"}:
            inclusive[func] += p
    return inclusive, exclusive


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help="an existing perf.data (default: record the command after --)")
    ap.add_argument("--top", type=int, default=40, help="hottest instructions to print")
    ap.add_argument("--modules", type=int, default=0, help="most recently built kernel modules to try "
                                                              "(default all, newest first: a module reused "
                                                              "from the cache may be old)")
    ap.add_argument("--cache", default=None, help="Warp's kernel cache (default: warp.config.kernel_cache_dir; "
                                                  "with --lines, the line-table builds' cache beside it)")
    ap.add_argument("--lines", action="store_true", help="by Python source line (see the docstring)")
    ap.add_argument("command", nargs=argparse.REMAINDER)
    args = ap.parse_args()
    for tool in ("perf", "objdump") + (("llvm-symbolizer",) if args.lines else ()):
        if shutil.which(tool) is None:
            sys.exit(f"cpu_profile: {tool} is not installed")
    cache = args.cache
    if cache is None:
        import warp as wp

        wp.config.quiet = True
        wp.init()
        cache = wp.config.kernel_cache_dir
        if args.lines:
            cache = line_table_cache(cache)
    data = args.data
    if data is None:
        command = args.command[1:] if args.command[:1] == ["--"] else args.command
        if not command:
            sys.exit("cpu_profile: give a command after --, or --data perf.data")
        data = os.path.join(tempfile.mkdtemp(), "perf.data")
        env = with_line_tables(os.environ, cache) if args.lines else None
        if subprocess.run(["perf", "record", "-o", data, "--", *command], env=env).returncode != 0:
            sys.exit(f"cpu_profile: the recorded command failed: {' '.join(command)}")
    # (Warp puts its version below $WARP_CACHE_PATH: the line-table cache's modules are a level down.)
    objects = sorted(glob.glob(os.path.join(cache, "**", "*.o"), recursive=True), key=os.path.getmtime, reverse=True)
    objects = objects[:args.modules] if args.modules > 0 else objects
    hot = hot_addresses(data)
    if not hot:
        sys.exit("cpu_profile: no unnamed (JIT) samples in the recording")
    matches, obj, base, code = locate(hot, objects)
    if obj is None or matches < 0.5 * min(150, len(hot)):
        sys.exit(f"cpu_profile: no module of the {len(objects)} newest explains the hot addresses")
    inside = [(p, a - base) for p, a in hot if 0 <= a - base <= max(code)]
    print(f"{os.path.basename(os.path.dirname(obj))}: base {base:#x}, {matches} of the top "
          f"{min(150, len(hot))} addresses are its instructions; {sum(p for p, _ in inside):.1f} % of all samples")
    if args.lines:
        inclusive, exclusive = by_source_line(obj, inside)
        total = sum(p for p, _ in inside)
        print("by wp.func, inclusive (% of the module's samples; the func's file:line):")
        for func, p in inclusive.most_common(args.top):
            print(f"{100 * p / total:6.2f} %  {func}")
        print("by Python line, exclusive:")
        for (func, line, text), p in exclusive.most_common(args.top):
            print(f"{100 * p / total:6.2f} %  {func} L{line}: {text}")
        return
    blocks = collections.Counter()
    for p, offset in inside:
        blocks[offset // 0x100 * 0x100] += p
    print("by 256-byte block (offset: % of samples):",
          " ".join(f"{k:x}:{v:.1f}" for k, v in sorted(blocks.items()) if v >= 0.4))
    for p, offset in sorted(inside, reverse=True)[: args.top]:
        print(f"{p:6.2f} %  {offset:6x}  {code.get(offset, '?')}")


if __name__ == "__main__":
    main()
