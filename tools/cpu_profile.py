#!/usr/bin/env python3
"""Where a CPU solve spends its time inside Warp's kernels: `perf record` samples, mapped onto
the kernels' object code in Warp's cache.

Warp's CPU backend loads each module's object file (`<kernel cache>/<module>/*.o`) into
anonymous memory, so perf reports bare addresses. The code is loaded at a page-aligned base: for
each recently built module and each page base near the hot addresses, count how many of them are
instruction starts of the module's `.ltext` (objdump); the base where nearly all are is the one.
Then the hot instructions read directly off the disassembly (session 25 found the stencil's last
pass and the sphere tests this way; BENCHMARKS.md, "The point masses on the CPU, second pass").

    python3 tools/cpu_profile.py [--top 40] [--modules 40] -- python3 my_solve.py
    python3 tools/cpu_profile.py --data perf.data          # an existing recording

Prints the module, its base, the share of samples per 256-byte block of its code, and the
hottest instructions with their share. Needs `perf` and `objdump` (binutils)."""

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
    """(matches, object, base, code) of the module and page base that explain the hot addresses."""
    top = [a for _, a in hot[:150]]
    best = (0, None, 0, {})
    for obj in objects:
        code = disassembly(obj)
        if not code:
            continue
        size = max(code)
        for base in {(a & ~0xFFF) - 0x1000 * k for a in top for k in range(size // 0x1000 + 1)}:
            matches = sum((a - base) in code for a in top if 0 <= a - base <= size)
            if matches > best[0]:
                best = (matches, obj, base, code)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help="an existing perf.data (default: record the command after --)")
    ap.add_argument("--top", type=int, default=40, help="hottest instructions to print")
    ap.add_argument("--modules", type=int, default=40, help="most recently built kernel modules to try")
    ap.add_argument("--cache", default=None, help="Warp's kernel cache (default: warp.config.kernel_cache_dir)")
    ap.add_argument("command", nargs=argparse.REMAINDER)
    args = ap.parse_args()
    for tool in ("perf", "objdump"):
        if shutil.which(tool) is None:
            sys.exit(f"cpu_profile: {tool} is not installed")
    data = args.data
    if data is None:
        command = args.command[1:] if args.command[:1] == ["--"] else args.command
        if not command:
            sys.exit("cpu_profile: give a command after --, or --data perf.data")
        data = os.path.join(tempfile.mkdtemp(), "perf.data")
        subprocess.run(["perf", "record", "-o", data, "--", *command], check=True)
    cache = args.cache
    if cache is None:
        import warp as wp

        wp.config.quiet = True
        wp.init()
        cache = wp.config.kernel_cache_dir
    objects = sorted(glob.glob(os.path.join(cache, "*", "*.o")), key=os.path.getmtime)[-args.modules:]
    hot = hot_addresses(data)
    if not hot:
        sys.exit("cpu_profile: no unnamed (JIT) samples in the recording")
    matches, obj, base, code = locate(hot, objects)
    if obj is None or matches < 0.5 * min(150, len(hot)):
        sys.exit(f"cpu_profile: no module of the {len(objects)} newest explains the hot addresses")
    inside = [(p, a - base) for p, a in hot if 0 <= a - base <= max(code)]
    print(f"{os.path.basename(os.path.dirname(obj))}: base {base:#x}, {matches} of the top "
          f"{min(150, len(hot))} addresses are its instructions; {sum(p for p, _ in inside):.1f} % of all samples")
    blocks = collections.Counter()
    for p, offset in inside:
        blocks[offset // 0x100 * 0x100] += p
    print("by 256-byte block (offset: % of samples):",
          " ".join(f"{k:x}:{v:.1f}" for k, v in sorted(blocks.items()) if v >= 0.4))
    for p, offset in sorted(inside, reverse=True)[: args.top]:
        print(f"{p:6.2f} %  {offset:6x}  {code.get(offset, '?')}")


if __name__ == "__main__":
    main()
