"""A case in a process of its own (`--isolate`, the default on CUDA): peak-memory counters start
clean, one framework's allocator cannot starve the next, and a crash or a hang
(`--case-timeout`) costs one row, not the table.

The parent writes the case as JSON; the child (`worker_main`) runs it and writes its record as
JSON (and the engine's V(·, 0) as .npy, the reference of the peers that follow)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from .cases import run_case
from .records import is_out_of_memory, new_record
from .workloads import WORKLOADS

TOOLS = Path(__file__).resolve().parent.parent
ROOT = TOOLS.parent
WORKER = "import sys; from benchmarks.isolation import worker_main; sys.exit(worker_main())"


def worker_main(argv: Sequence[str] | None = None) -> int:
    """The child: spec JSON path in, record JSON path out."""
    spec_path, result_path = list(sys.argv[1:] if argv is None else argv)
    with open(spec_path) as f:
        spec = json.load(f)
    reference = np.load(spec["reference"]) if spec.get("reference") and os.path.exists(spec["reference"]) else None
    record, value = run_case(spec["workload"], spec["solver"], spec["device"], spec["repeats"], spec["smoke"],
                             spec.get("horizon"), reference, spec.get("budget_s"), spec.get("peers_dir"),
                             tolerance=spec.get("tolerance", 1e-4))
    if value is not None and spec.get("value_out"):
        folder = os.path.dirname(spec["value_out"]) or "."
        if shutil.disk_usage(folder).free > 3 * value.nbytes:
            np.save(spec["value_out"], value)
    with open(result_path, "w") as f:
        json.dump(record, f)
    return 0


def run_isolated(spec: dict, workdir: str, timeout: float | None, echo: bool) -> dict:
    """Run the case `spec` in a child process; its record, or one saying how the child died."""
    tag = f"{spec['workload']}.{spec['solver']}"
    spec_path = os.path.join(workdir, tag + ".spec.json")
    result_path = os.path.join(workdir, tag + ".result.json")
    log_path = os.path.join(workdir, tag + ".log")
    with open(spec_path, "w") as f:
        json.dump(spec, f)
    env = dict(os.environ)
    path = [str(TOOLS), str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join(path)
    with open(log_path, "wb") as log:
        proc = subprocess.Popen([sys.executable, "-c", WORKER, spec_path, result_path], env=env, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        try:
            rc = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            rc = None
    with open(log_path, "rb") as f:
        log_text = f.read().decode(errors="replace")
    if echo and log_text.strip():
        sys.stderr.write(log_text)
    if os.path.exists(result_path):
        with open(result_path) as f:
            return json.load(f)
    problem = WORKLOADS[spec["workload"]].problem(spec["smoke"], spec.get("horizon"))
    record = new_record(spec["workload"], spec["solver"], problem, spec["device"])
    tail = " | ".join(line.strip() for line in log_text.strip().splitlines()[-3:])
    if rc is None:
        record["status"], record["message"] = "timeout", f"killed after {timeout:g} s"
    elif is_out_of_memory(RuntimeError(log_text[-4000:])):
        record["status"], record["message"] = "OOM", f"process died (rc={rc}): {tail[-200:]}"
    else:
        record["status"], record["message"] = "error", f"process died (rc={rc}): {tail[-200:]}"
    return record
