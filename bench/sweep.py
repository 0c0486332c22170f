"""A sweep of 12 jobs on a loopback Dask cluster against local processes: identical results, and each wall time.

Jobs: Table 1 (abstract landmarks) in one and two rooms x place.rt 0.95 / 0.97 x 3 seeds, --cycles each,
--animats 2. The cluster (``dask scheduler`` + ``dask worker --nworkers 2 --nthreads 1``, started by this
bench, OPENBLAS_NUM_THREADS=1 in their environment) and the peer (a ProcessPoolExecutor of 2) run the very
same ``robotd.sweep`` code path; the figures are compared job by job.

    python bench/sweep.py [--cycles 3000] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from common import free_port  # noqa: E402

from robotd import sweep as S  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=3000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    jobs = S.jobs("table1", ["one-room", "two-rooms"], [("place.rt", [0.95, 0.97])], 3, landmarks="abstract",
                  cycles=args.cycles, animats=2)
    quiet = lambda m: None  # noqa: E731
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        local = S.sweep(jobs, os.path.join(tmp, "local"), S.executor(None, 2), log=quiet)
        local_s = time.perf_counter() - t
        port = free_port()
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
        dask = os.path.join(os.path.dirname(sys.executable), "dask")
        procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                  env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
                 subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2", "--nthreads", "1",
                                   "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        try:
            t = time.perf_counter()
            cluster = S.sweep(jobs, os.path.join(tmp, "dask"), S.executor(f"tcp://127.0.0.1:{port}"), log=quiet)
            cluster_s = time.perf_counter() - t
        finally:
            for p in procs:
                p.terminate()
            for p in procs:
                p.wait(20)
    same = all(local[j.name]["figures"] == cluster[j.name]["figures"] for j in jobs)
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cpu, Python {platform.python_version()}",
           "jobs": len(jobs), "cycles": args.cycles, "identical": same, "local_processes_s": local_s,
           "dask_cluster_s": cluster_s, "dask_over_local": cluster_s / local_s}
    if args.json:
        print(json.dumps(out))
        return
    print(f"sweep, {out['machine']}: {len(jobs)} Table 1 jobs (abstract, {args.cycles} cycles, 2 animats)")
    print(f"  local processes (2)           {local_s:7.1f} s")
    print(f"  loopback Dask, 2 workers      {cluster_s:7.1f} s   dask/local {cluster_s / local_s:.2f}  (with the "
          f"client's connection to the cluster)")
    print(f"  results identical job by job: {same}")


if __name__ == "__main__":
    main()
