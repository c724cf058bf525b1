"""Run a grapple campaign on Ray: one task per shard, each calling the grapple binary, then
`grapple batch merge` (docs/design.md section 19). The work stays in the binary; this
driver only places it.

    python python/grapple_ray.py s3://bucket/campaign/ --out s3://bucket/results \\
        --shards 8 [--grapple PATH] [--retries 2] [--address auto]

Each task runs `grapple batch INPUTS --out OUT --shard I/N --jobs 1 --quiet`. A task
whose run did not finish (no summary line: the process was killed, the store refused,
the binary is missing) raises, and Ray runs it again, up to --retries times; a shard is
idempotent, so a retry leaves the dataset a clean run would. A recording that fails is not
a task failure: it is a row of the status table. The object-storage credentials are the
standard variables (AWS_*, GOOGLE_*, AZURE_*), passed to the tasks' environment.
"""

import argparse
import os
import shutil
import subprocess
import sys

import ray

#: Environment variables a task needs from the driver: the store's credentials and endpoint.
PASSED = ("AWS_", "GOOGLE_", "AZURE_")


def shard_command(grapple, inputs, out, index, count, preset):
    """The command line of shard `index` of `count`."""
    return [grapple, "batch", *inputs, "--out", out, "--shard", f"{index}/{count}",
            "--jobs", "1", "--quiet", "--preset", preset]


@ray.remote
def run_shard(command, env):
    """Runs one shard; returns its summary line. Raises when the run did not finish."""
    done = subprocess.run(command, env={**os.environ, **env}, capture_output=True, text=True)
    summary = [line for line in done.stdout.splitlines() if line.startswith("batch: ")]
    if not summary:
        raise RuntimeError(f"{' '.join(command)}: exit {done.returncode}: {done.stderr.strip()}")
    return summary[0]


def campaign(inputs, out, shards, grapple="grapple", retries=2, preset="grapple"):
    """Runs every shard as a Ray task (retried), then merges; returns the merge's exit."""
    env = {k: v for k, v in os.environ.items() if k.startswith(PASSED)}
    task = run_shard.options(max_retries=retries, retry_exceptions=True)
    futures = [task.remote(shard_command(grapple, inputs, out, i, shards, preset), env)
               for i in range(shards)]
    for line in ray.get(futures):
        print(line, file=sys.stderr)
    merged = subprocess.run([grapple, "batch", "merge", out])
    return merged.returncode


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("inputs", nargs="+", help="recordings: folders, patterns or URLs")
    p.add_argument("--out", required=True, help="output folder or URL")
    p.add_argument("--shards", type=int, default=4, help="Ray tasks, one shard each")
    p.add_argument("--grapple", default=shutil.which("grapple") or "grapple",
                   help="the grapple binary (on every node)")
    p.add_argument("--retries", type=int, default=2, help="re-runs of a failed shard")
    p.add_argument("--preset", default="grapple")
    p.add_argument("--address", default=None,
                   help="a Ray cluster (default: a local instance on this machine's cores)")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of a local instance")
    a = p.parse_args()
    if a.address:
        ray.init(address=a.address)
    else:
        ray.init(num_cpus=a.num_cpus, include_dashboard=False)
    sys.exit(campaign(a.inputs, a.out, a.shards, a.grapple, a.retries, a.preset))


if __name__ == "__main__":
    main()
