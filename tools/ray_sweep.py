#!/usr/bin/env python3
"""Run a recell sweep as shards on a Ray cluster and merge them.

    python3 tools/ray_sweep.py --address ADDRESS --shards N [--json] [--out DIR] \
        -- sweep SCENARIO --samples S --seed X [--vary ... --set ...]

Each shard K/N is one Ray task that runs `recell <sweep args> --shard K/N
--result FILE` on a worker (the `recell` binary must be on the workers'
PATH, or give --recell PATH valid on every node) and returns the result
file's text. A shard whose task fails (non-zero exit, lost worker) is run
again, up to --retries times. A progress bar on stderr counts the shards
done; the shards' files are written to --work-dir and merged here with
`recell sweep merge`, whose summary (text, or JSON with --json) is what one
run of the whole sweep prints.

`--local-cluster W` starts a cluster on this machine instead (a head and W
worker nodes, 127.0.0.1 only, no dashboard) for tests and trials.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

import ray


@ray.remote(num_cpus=1)
def run_shard(recell, sweep_args, k, n):
    """Runs shard k/n on this worker; returns the result file's text."""
    with tempfile.TemporaryDirectory(prefix="recell-shard-") as tmp:
        result = os.path.join(tmp, f"shard-{k}-of-{n}.json")
        cmd = [recell, *sweep_args, "--shard", f"{k}/{n}", "--result", result, "--threads", "1", "--json"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"shard {k}/{n}: `{' '.join(cmd)}` exited {done.returncode}: {done.stderr.strip()}")
        with open(result, encoding="utf-8") as f:
            return f.read()


def progress(done, total, started):
    """One line of progress on stderr."""
    width = 40
    filled = int(width * done / total) if total else width
    rate = done / max(time.time() - started, 1e-9)
    sys.stderr.write(f"\r[{'#' * filled}{'-' * (width - filled)}] {done}/{total} shards, {rate:.2f}/s")
    sys.stderr.flush()


def start_local_cluster(workers):
    """A head and `workers` worker nodes on 127.0.0.1 (ray.cluster_utils)."""
    from ray.cluster_utils import Cluster

    node = {"num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False}
    cluster = Cluster(initialize_head=True, head_node_args=dict(node))
    for _ in range(workers):
        cluster.add_node(**node)
    cluster.wait_for_nodes()
    return cluster


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--address", help="the Ray cluster (ray://host:10001, host:6379 or auto)")
    p.add_argument("--local-cluster", type=int, metavar="W", help="start a local cluster with W worker nodes instead")
    p.add_argument("--shards", type=int, required=True, help="number of shards (tasks)")
    p.add_argument("--retries", type=int, default=3, help="runs of a failed shard beyond the first")
    p.add_argument("--recell", default=shutil.which("recell") or "recell", help="the recell binary on the workers")
    p.add_argument("--work-dir", help="where the shards' result files go (default: a temporary folder)")
    p.add_argument("--json", action="store_true", help="print the merged summary as JSON")
    p.add_argument("--out", help="folder for the merged sweep's plots and CSV")
    p.add_argument("sweep", nargs=argparse.REMAINDER, help="-- sweep SCENARIO [flags]: the recell arguments")
    a = p.parse_args()
    sweep = a.sweep[1:] if a.sweep[:1] == ["--"] else a.sweep
    if not sweep or sweep[0] != "sweep":
        p.error("give the sweep after --: -- sweep SCENARIO --samples N ...")
    if any(f in sweep for f in ("--shard", "--result")):
        p.error("--shard and --result are set per task; leave them out of the sweep")
    if a.shards < 1:
        p.error("--shards: expected at least 1")
    if (a.address is None) == (a.local_cluster is None):
        p.error("give exactly one of --address and --local-cluster")

    cluster = None
    if a.local_cluster is not None:
        cluster = start_local_cluster(a.local_cluster)
        ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=a.address, log_to_driver=False)
    work = a.work_dir or tempfile.mkdtemp(prefix="recell-ray-sweep-")
    os.makedirs(work, exist_ok=True)
    try:
        pending = {}
        attempts = {}
        for k in range(1, a.shards + 1):
            pending[run_shard.remote(a.recell, sweep, k, a.shards)] = k
            attempts[k] = 1
        files = {}
        started = time.time()
        progress(0, a.shards, started)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            ref = ready[0]
            k = pending.pop(ref)
            try:
                text = ray.get(ref)
            except Exception as e:  # a failed shard runs again
                if attempts[k] > a.retries:
                    sys.stderr.write(f"\nshard {k}/{a.shards} failed {attempts[k]} times: {e}\n")
                    return 1
                attempts[k] += 1
                sys.stderr.write(f"\nshard {k}/{a.shards} failed, running it again ({e})\n")
                pending[run_shard.remote(a.recell, sweep, k, a.shards)] = k
                continue
            path = os.path.join(work, f"shard-{k}-of-{a.shards}.json")
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
            files[k] = path
            progress(len(files), a.shards, started)
        sys.stderr.write("\n")
    finally:
        ray.shutdown()
        if cluster is not None:
            cluster.shutdown()
    merge = [a.recell, "sweep", "merge", *[files[k] for k in sorted(files)]]
    if a.json:
        merge.append("--json")
    if a.out:
        merge += ["--out", a.out]
    return subprocess.run(merge).returncode


if __name__ == "__main__":
    sys.exit(main())
