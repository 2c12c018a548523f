"""Timing helpers and the machine description printed with every report."""

from __future__ import annotations

import os
import platform
import time

import numpy as np


def machine() -> dict:
    info = {"python": platform.python_version(), "cpu_count": os.cpu_count(), "platform": platform.platform()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    from importlib.metadata import PackageNotFoundError, version

    for pkg in ("drake", "numpy", "ikpy", "pybullet"):
        try:
            info[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    return info


def stats_ms(times_s) -> dict:
    a = np.asarray(times_s, float) * 1000.0
    if a.size == 0:
        return {"median_ms": None, "p95_ms": None}
    return {"median_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95))}


class Timer:
    def __enter__(self):
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.s = time.perf_counter() - self.t0


def table(rows: list, columns: list) -> str:
    """A markdown table of dict rows."""

    def fmt(v):
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
        return str(v)

    out = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    out += ["| " + " | ".join(fmt(r.get(c)) for c in columns) + " |" for r in rows]
    return "\n".join(out)
