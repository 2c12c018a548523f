"""The child process of :func:`drake_grasp.bounds.run_isolated`: one native job on arrays.

Run as ``python -I native_worker.py JOB REQUEST.npz RESULT.npz MEMORY_BYTES CPU_SECONDS``
(it imports nothing of the package, so that it starts without loading Drake). It lowers its
own limits first (memory, and CPU time, so that it ends even if its parent dies), then reads
the request, runs the job and writes the result to a temporary name that it renames into
place; the parent reads nothing else. Exit codes: 0 done, 12 out of
memory (an allocation that failed cleanly), 1 any other error (on stderr). A job that
crashes dies of its signal; one that runs too long is killed by the parent.
"""

from __future__ import annotations

import os
import resource
import sys

EXIT_MEMORY = 12


def _limit(memory: int, cpu: int) -> None:
    """The data segment (every private writable mapping, heap and anonymous mmap alike), the
    CPU time, and no core file; where the system does not enforce a limit, the parent's watch
    still does."""
    limits = (
        (getattr(resource, "RLIMIT_DATA", None), memory),
        (resource.RLIMIT_CPU, cpu),
        (resource.RLIMIT_CORE, 0),
    )
    for which, value in limits:
        if which is None:
            continue
        try:
            _, hard = resource.getrlimit(which)
            resource.setrlimit(which, (value if hard == resource.RLIM_INFINITY else min(value, hard), hard))
        except (ValueError, OSError):
            pass


def simplify(arrays: dict, params: dict) -> dict:
    """Quadric decimation of ``v``, ``f`` to ``params["target"]`` faces (fast-simplification)."""
    import fast_simplification

    v, f = fast_simplification.simplify(arrays["v"], arrays["f"], target_count=int(params["target"]))
    return {"v": v, "f": f}


def decompose(arrays: dict, params: dict) -> dict:
    """CoACD (``params["coacd"]``) on each closed shell ``v{k}``, ``f{k}``, simplified to
    ``params["max_faces"]`` first; the result holds each shell's pieces as ``s{k}_v{i}``,
    ``s{k}_f{i}`` and their count ``n{k}``."""
    import coacd
    import numpy as np

    coacd.set_log_level("error")
    max_faces = int(params["max_faces"])
    out = {}
    for k in range(int(params["shells"])):
        v, f = arrays[f"v{k}"], arrays[f"f{k}"]
        if len(f) > max_faces:  # the decomposition's time grows with the faces; its pieces do not need them
            import fast_simplification

            v, f = fast_simplification.simplify(v, f, target_count=max_faces)
        parts = coacd.run_coacd(coacd.Mesh(np.asarray(v, float), np.asarray(f, np.int64)), **params["coacd"])
        out[f"n{k}"] = np.array(len(parts))
        for i, (pv, pf) in enumerate(parts):
            out[f"s{k}_v{i}"], out[f"s{k}_f{i}"] = np.asarray(pv, float), np.asarray(pf, np.int64)
    return out


JOBS = {"simplify": simplify, "decompose": decompose}


def main(argv) -> int:
    job, request_path, result_path, memory, cpu = argv
    _limit(int(memory), int(cpu))
    try:
        import json

        import numpy as np

        with np.load(request_path) as data:
            arrays = {k: data[k] for k in data.files if k != "params"}
            params = json.loads(str(data["params"]))
        result = JOBS[job](arrays, params)
        tmp = f"{result_path}.part"
        with open(tmp, "wb") as f:
            np.savez(f, **result)
        os.replace(tmp, result_path)
    except MemoryError:
        return EXIT_MEMORY
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
