"""tools/cpu_profile.py --lines: perf samples of a CPU solve named by the kernels' Python lines.

The mapping from Warp's generated C++ to the Python line is checked on a fragment of that source;
the whole tool on a real solve where perf may record here (skipped with the reason otherwise)."""

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
import cpu_profile  # noqa: E402

GENERATED = textwrap.dedent("""\
    // /repo/kernels/stencil.py:98
    static wp::float32 stencil_search_func__locals__pass_value_0(
    {
        // forward
        // def pass_value(s_low: float, s_high: float, f: float) -> float:       <L 99>
        // return s_low + f * (s_high - s_low)                                   <L 104>
        var_0 = wp::sub(var_s_high, var_s_low);
        var_1 = wp::mul(var_f, var_0);
        return var_1;
    }
    // /repo/kernels/step.py:57
    static void gbe_step(
    {
        var_9 = wp::tid();
    """).splitlines()


def test_a_generated_line_is_named_by_the_comment_above_it_in_its_func():
    assert cpu_profile.python_line(GENERATED, 8) == ("stencil.py:98", 104, "return s_low + f * (s_high - s_low)")
    assert cpu_profile.python_line(GENERATED, 5) == ("stencil.py:98", 99,
                                                     "def pass_value(s_low: float, s_high: float, f: float) -> float:")
    # Below the next func's header, before its first comment: that func, no line.
    assert cpu_profile.python_line(GENERATED, 14) == ("step.py:57", 0, "")
    assert cpu_profile.python_line(GENERATED, 0) == ("?", 0, "")  # line 0: no line from the compiler


def test_the_recorded_command_compiles_its_kernels_with_line_tables(tmp_path):
    # Its own kernel cache: Warp names a CPU object by its target flags only, so the usual cache
    # would load a module built without line tables as it is.
    cache = cpu_profile.line_table_cache(str(tmp_path / "kernels") + "/")
    assert cache == str(tmp_path / "kernels-line-tables")
    env = cpu_profile.with_line_tables({"PYTHONPATH": "/elsewhere", "WARP_CACHE_PATH": str(tmp_path / "kernels")},
                                       cache)
    assert env["WARP_CACHE_PATH"] == cache
    site, rest = env["PYTHONPATH"].split(os.pathsep)
    assert rest == "/elsewhere"
    script = "import warp; print(warp.config.cpu_compiler_flags)"
    flags = subprocess.run([sys.executable, "-c", script], env={**os.environ, **env}, capture_output=True,
                           text=True, check=True).stdout
    assert flags.strip().endswith(cpu_profile.LINE_TABLES) and "-march=native" in flags


def _perf_records() -> str | None:
    """Why perf cannot record here, or None."""
    for tool in ("perf", "objdump", "llvm-symbolizer"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed"
    probe = subprocess.run(["perf", "record", "-e", "task-clock", "-o", os.devnull, "--", "true"],
                           capture_output=True, text=True)
    return None if probe.returncode == 0 else "perf record is not permitted here: " + probe.stderr.strip()[-120:]


@pytest.mark.skipif(_perf_records() is not None, reason=str(_perf_records()))
def test_a_solves_samples_are_named_by_the_step_kernels_python_lines(tmp_path):
    solve = textwrap.dedent("""\
        import gbe_warp as gbe
        from gbe_warp import dynamics, objectives
        grid = gbe.Grid(lower=[-1, -1], upper=[1, 1], points=[120, 120])
        problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.05, -0.05], [0.05, 0.05], [9, 9]),
                              dynamics=dynamics.integrator(2), horizon=60,
                              objective=objectives.additive(step_cost=0.1, state_weight=[1.0, 1.0]))
        for _ in range(4):
            gbe.solve(problem, device="cpu", keep="final", threads=1)
        """)
    (tmp_path / "solve.py").write_text(solve)
    env = {**os.environ, "WARP_CACHE_PATH": str(tmp_path / "cache")}
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "cpu_profile.py"), "--lines", "--top", "60",
                          "--", sys.executable, "solve.py"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    inclusive = out.stdout.split("by wp.func, inclusive")[1].split("by Python line")[0]
    shares = {line.split("%")[1].strip(): float(line.split("%")[0]) for line in inclusive.splitlines()[1:]}
    # The search over a node's inputs (its loop inlines the interpolation) holds most samples.
    search = [p for func, p in shares.items() if func.startswith("input_search.py:")]
    assert search and max(search) > 50.0, shares
    exclusive = out.stdout.split("by Python line, exclusive:")[1].splitlines()[1:]
    named = [line for line in exclusive if " L0: " not in line]
    assert sum(float(line.split("%")[0]) for line in exclusive) > 80.0
    assert sum(float(line.split("%")[0]) for line in named) > 60.0, exclusive  # most have a Python line
