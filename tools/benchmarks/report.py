"""The records as a markdown table or as JSON, with the run's environment."""

from __future__ import annotations

import json
import platform
import time
from typing import Sequence

import numpy as np

from .engine import NAME as ENGINE


def format_seconds(value) -> str:
    if value is None:
        return "—"
    if value >= 100:
        return f"{value:.0f} s"
    if value >= 1:
        return f"{value:.2f} s"
    return f"{value * 1e3:.3g} ms"


def _number(value, spec: str, scale: float = 1.0) -> str:
    if value is None:
        return "—"
    return format(value * scale if scale != 1.0 else value, spec)


def status_text(r: dict) -> str:
    if r["status"] == "ok":
        return "ok"
    return f"{r['status']} ({r['message']})" if r["message"] else r["status"]


def environment(device: str) -> dict:
    """What the table was measured with (versions, platform, date)."""
    import gbe_warp as gbe

    return {
        "gbe_warp": gbe.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "device": device,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def format_markdown(records: Sequence[dict], meta: dict | None = None) -> str:
    lines = []
    names = sorted({r["device_name"] for r in records if r.get("device_name")})
    versions: dict = {}
    for r in records:
        versions.update(r.get("versions") or {})
    if meta:
        lines.append(f"Device: {meta.get('device')} ({', '.join(names) or 'unknown'}); gbe-warp {meta.get('gbe_warp')}, "
                     + ", ".join(f"{k} {v}" for k, v in sorted(versions.items())) + f"; {meta.get('date')}")
        lines.append("")
    lines.append("| workload | solver | sweep | ms/step | G pairs/s | peak GiB | set-up s | warm-up s | "
                 "max abs ΔV | mask ≠ | runs | engine faster | status |")
    lines.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for r in records:
        lines.append(
            "| " + " | ".join([
                f"{r['workload']} ({r['size']})",
                r["solver"],
                format_seconds(r.get("sweep_s")),
                _number(r.get("step_ms"), ".3g"),
                _number(r.get("pairs_per_s"), ".3g", 1e-9),
                _number(r.get("peak_bytes"), ".2f", 1.0 / (1 << 30)),
                _number(r.get("setup_s"), ".2f"),
                _number(r.get("warmup_s"), ".2f"),
                "ref" if r["solver"] == ENGINE and r["status"] == "ok" else _number(r.get("max_abs_dv"), ".2g"),
                "" if r["solver"] == ENGINE else _number(r.get("mask_mismatch"), "d"),
                str(r.get("runs") or 0),
                "" if r.get("speedup") is None else f"{r['speedup']:.1f}×",
                status_text(r).replace("|", "/"),
            ]) + " |"
        )
    lines.append("")
    lines.append("sweep: median over the timed runs of the whole backward sweep (terminal + T steps, device "
                 "synchronised, warm-up excluded); G pairs/s = nodes × inputs × T / sweep / 10⁹; peak: device "
                 "memory high-water of the case (engine: Warp mempool or its memory plan); set-up: engine "
                 "allocation + graph capture, peers' precomputation (W for torch_sparse); warm-up: first run "
                 "(compilation for torch_compile and jax_scan); engine faster: peer sweep / engine sweep.")
    plans = [f"{r['workload']}: {r['notes']}" for r in records
             if r["solver"] == ENGINE and r["status"] == "ok" and r.get("notes")]
    if plans:
        lines.append("")
        lines.append("Engine plans: " + "; ".join(plans) + ".")
    return "\n".join(lines) + "\n"


def format_json(records: Sequence[dict], meta: dict | None = None) -> str:
    return json.dumps({"meta": meta or {}, "results": list(records)}, indent=2, default=float) + "\n"
