"""Registers, stack frame (spills) and code size of a solve's CUDA kernels, for sm_90 (H100/H200),
without a GPU: each workload's kernels are compiled ahead of time by Warp's bundled NVRTC and
the attributes are read from the cubin's `.nv.info` section; `--launched` reports every kernel
the plan launches (the block passes, the mask, the tables too) and adds, from the PTX, its
local-memory accesses and integer divisions, each with `--lines` by the Python line it comes from.

    PYTHONPATH=$PWD python3 tools/kernel_report.py [--arch 90] [--only dubins,point_mass] [--interpolation stencil]
    PYTHONPATH=$PWD python3 tools/kernel_report.py --launched --only double_integrator_6d --tree [--lines]

The kernels are those of the plan `gbe.plan_step(problem, "cuda:0")` chooses (input blocks
included), which needs no GPU to be chosen; `--launched` runs a one-step, one-thread CPU solve of
the workload's smoke size with that plan and records what it launches.

Registers decide occupancy (65,536 per SM: ≤ 32 per thread for 64 warps, ≤ 64 for 32); a
non-zero frame means local memory, usually spills of arrays indexed at run time. Both bound the
6-D's passes once (BENCHMARKS.md runs 9–12): a struct's vectors indexed by a run-time axis, kept
in each thread's local memory, and run-time int32 divisions (`div/rem.s32`, ~22 instructions each;
Warp's own launch-index division is one `div.u32` that only multi-dimensional launches take)."""

import argparse
import re
import struct
import sys
import tempfile
from pathlib import Path

import warp as wp

_TOOLS = Path(__file__).resolve().parent
if str(_TOOLS) not in sys.path:
    sys.path.insert(0, str(_TOOLS))

#: `.nv.info` attribute codes (EIATTR_*) of the values reported.
REGCOUNT, FRAME_SIZE, MAX_STACK_SIZE = 0x2F, 0x11, 0x23
#: `.nv.info` value formats: no value, 2-byte value, sized block.
EIFMT_NVAL, EIFMT_HVAL, EIFMT_SVAL = 0x01, 0x03, 0x04


def elf_sections(data: bytes) -> dict[str, bytes]:
    """Section name -> contents of a 64-bit little-endian ELF file."""
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    headers = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    names = headers[shstrndx]
    strtab = data[names[4]:names[4] + names[5]]
    out = {}
    for h in headers:
        name = strtab[h[0]:strtab.index(b"\0", h[0])].decode()
        out[name] = data[h[4]:h[4] + h[5]] if h[1] != 8 else b""  # 8: NOBITS
    return out


def function_attributes(info: bytes) -> dict[int, dict[int, int]]:
    """Per function symbol index, {attribute: value} for the (symbol, value) attributes."""
    out: dict[int, dict[int, int]] = {}
    pos = 0
    while pos + 2 <= len(info):
        fmt, attr = info[pos], info[pos + 1]
        pos += 2
        if fmt == EIFMT_NVAL:
            continue
        if fmt == EIFMT_HVAL:
            pos += 2
            continue
        size, = struct.unpack_from("<H", info, pos)
        pos += 2
        if fmt == EIFMT_SVAL and size == 8 and attr in (REGCOUNT, FRAME_SIZE, MAX_STACK_SIZE):
            symbol, value = struct.unpack_from("<II", info, pos)
            out.setdefault(symbol, {})[attr] = value
        pos += size
    return out


def symbol_names(sections: dict[str, bytes]) -> list[str]:
    """The names of the ELF symbols in `.symtab` order (the index `.nv.info` attributes name)."""
    table, strings = sections.get(".symtab", b""), sections.get(".strtab", b"")
    names = []
    for at in range(0, len(table) - 23, 24):  # Elf64_Sym: 24 bytes, st_name first
        start, = struct.unpack_from("<I", table, at)
        names.append(strings[start:strings.index(b"\0", start)].decode() if start < len(strings) else "")
    return names


def cubin_report(path: Path) -> list[dict]:
    """One row per kernel of the cubin: its registers, frame (spill) and stack bytes, code bytes,
    each kernel named by its symbol (the attributes' symbol index into `.symtab`)."""
    sections = elf_sections(path.read_bytes())
    attrs = function_attributes(sections.get(".nv.info", b""))
    names = symbol_names(sections)
    rows = []
    for symbol, values in sorted(attrs.items()):
        if REGCOUNT not in values:
            continue
        name = names[symbol] if symbol < len(names) else ""
        short = re.search(r"(gbe_[a-z_]+?|lab_[a-z0-9_]+?)_[0-9a-f]{8}", name)
        rows.append({"kernel": short.group(1) if short else name[:60], "registers": values[REGCOUNT],
                     "frame_bytes": values.get(FRAME_SIZE, 0), "stack_bytes": values.get(MAX_STACK_SIZE, 0),
                     "code_bytes": len(sections.get(".text." + name, b""))})
    return rows


def workload_kernels(problem, device: str = "cuda:0", interpolation: str | None = None):
    """(plan, step kernels) that `solve` would launch for `problem` on `device` (with the
    `interpolation` override of plan_step, if given)."""
    import gbe_warp as gbe
    from gbe_warp.kernels.step import build_step_kernels

    n, m = problem.state_dim, problem.input_dim
    stage, _, empty = problem.objective.funcs(n, m)
    plan = gbe.plan_step(problem, device, interpolation=interpolation)
    return plan, build_step_kernels(n, m, problem.dynamics.func, stage, empty, plan)


LOCAL = re.compile(r"\b(?:ld|st)\.local\b")
DIVISION = re.compile(r"\b(?:div|rem)\.[su]32\b")
SIGNED_DIVISION = re.compile(r"\b(?:div|rem)\.s32\b")


def launched_kernels(problem, plan) -> dict:
    """{module name: Warp module} of every kernel a one-step, one-thread CPU solve with `plan`
    launches (each of the engine's kernels is a module of its own)."""
    import gbe_warp as gbe

    launched, launch = {}, wp.launch

    def recording(kernel, *args, **kwargs):
        launched.setdefault(kernel.module.name, kernel.module)
        return launch(kernel, *args, **kwargs)

    wp.launch = recording
    try:
        gbe.solve(problem.with_horizon(1), device="cpu", keep="final", plan=plan, threads=1)
    finally:
        wp.launch = launch
    return dict(sorted(launched.items()))


def ptx_counts(ptx: str) -> dict:
    """A PTX's instructions, local-memory accesses and integer divisions (all, and signed)."""
    lines = [s.strip() for s in ptx.splitlines()]
    code = [s for s in lines if s.endswith(";") and not s.startswith(("//", "."))]
    return {"instructions": len(code), "local": sum(bool(LOCAL.search(s)) for s in code),
            "divisions": sum(bool(DIVISION.search(s)) for s in code),
            "signed_divisions": sum(bool(SIGNED_DIVISION.search(s)) for s in code)}


def ptx_lines(ptx: str) -> dict:
    """Local accesses and divisions by the file:line of their `.loc` (PTX built with line info)."""
    files = {m.group(1): Path(m.group(2)).name for m in re.finditer(r'^\s*\.file\s+(\d+)\s+"([^"]+)"', ptx, re.M)}
    where, found = "?", {"local_at": {}, "divisions_at": {}}
    for line in ptx.splitlines():
        loc = re.match(r"\s*\.loc\s+(\d+)\s+(\d+)", line)
        if loc and int(loc.group(2)) > 0:
            where = f"{files.get(loc.group(1), '?')}:{loc.group(2)}"
        for key, pattern in (("local_at", LOCAL), ("divisions_at", DIVISION)):
            if not loc and pattern.search(line):
                found[key][where] = found[key].get(where, 0) + 1
    return found


def module_report(module, tmp: Path, arch: int = 90, lines: bool = False) -> dict:
    """One launched kernel's cubin attributes and PTX counts."""
    cubins = wp.compile_aot_module(module, arch=arch, module_dir=tmp / "cubin", use_ptx=False)
    rows = [row for cubin in cubins if str(cubin).endswith(".cubin") for row in cubin_report(Path(cubin))]
    ptx = Path(wp.compile_aot_module(module, arch=arch, module_dir=tmp / "ptx", use_ptx=True)[0]).read_text()
    row = {**(rows[0] if rows else {}), **ptx_counts(ptx)}
    return {**row, **ptx_lines(ptx)} if lines else row


def main(argv=None) -> int:
    from benchmarks import WORKLOADS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arch", type=int, default=90)
    ap.add_argument("--only", default="dubins,point_mass,point_mass_moving,dubins_large,double_integrator_6d")
    ap.add_argument("--interpolation", default=None, help="override the plan's interpolation (e.g. stencil)")
    ap.add_argument("--launched", action="store_true", help="every kernel the plan launches, with PTX counts")
    ap.add_argument("--tree", action="store_true", help="with --launched: the block passes' tree, not by levels")
    ap.add_argument("--lines", action="store_true", help="with --launched: line info, counts by Python line")
    args = ap.parse_args(argv)
    wp.config.quiet = True
    if args.lines:
        wp.config.lineinfo = True  # another kernel hash: the CPU kernels compile again too
    wp.init()
    if args.launched:
        return launched_report(args)
    print("| workload | kernel | registers | frame (spill) bytes | code bytes |")
    print("|---|---|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only.split(","):
            plan, kernels = workload_kernels(WORKLOADS[name].problem(), interpolation=args.interpolation)
            for kernel in kernels:
                out = Path(tmp) / f"{name}_{kernel.key}"
                wp.compile_aot_module(kernel.module, arch=args.arch, module_dir=out, use_ptx=False)
                for cubin in sorted(out.glob("*.cubin")):
                    for row in cubin_report(cubin):
                        print(f"| {name} | {row.get('kernel', '?')} | {row['registers']} | {row['frame_bytes']} | "
                              f"{row.get('code_bytes', 0):,} |")
            print(f"<!-- {name} plan: {plan.describe()} -->")
    return 0


def launched_report(args) -> int:
    """`--launched`: one JSON line a kernel the plan launches (the workloads' smoke sizes)."""
    import json

    import gbe_warp as gbe
    from benchmarks import WORKLOADS

    for name in args.only.split(","):
        problem = WORKLOADS[name].problem(smoke=True)
        overrides = {"pass_levels": False} if args.tree else {}
        plan = gbe.plan_step(problem, "cuda:0", graph=False, interpolation=args.interpolation, **overrides)
        print(json.dumps({"workload": name, "plan": plan.describe()}), flush=True)
        for module_name, module in launched_kernels(problem, plan).items():
            with tempfile.TemporaryDirectory() as tmp:
                row = module_report(module, Path(tmp), args.arch, args.lines)
            print(json.dumps({"workload": name, "module": module_name, **row}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
