#!/usr/bin/env python3
"""simulate-locally.py: check the Kubernetes manifests here without a cluster.

Parses montecarlo-indexed-job.yaml and merge-job.yaml (PyYAML), checks the Indexed Job's shape
(completionMode Indexed, SHARDS = completions, the merge job's SHARDS the same), then runs the
pods' own command lines (command + args, through /bin/sh as in the container) on this machine:
all `completions` pods at once with JOB_COMPLETION_INDEX = 0 … completions-1 and the
manifest's env, then the merge job's command, then an unsharded `dtras montecarlo` of the same
scenario and draws, and compares the merged CSV with it byte for byte. Prints PASS or FAIL;
exits 0 only on PASS.

What is mapped to this machine: DATA (/data, the PVC) -> a temporary folder; the /opt/dtras
prefix of SCENARIO -> this checkout; `dtras` and `dtras-merge` on PATH -> DTRAS_BIN and
deploy/slurm/merge.sh, as the Dockerfile installs them. Not simulated: the image, the
volume, scheduling, retries.

Environment: DTRAS_BIN (default: dtras on PATH), DRAWS (overrides the manifest's, to keep the
check short), WORK (default: a new temporary folder, kept).
"""
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent


def die(msg):
    sys.exit(f"simulate-locally.py: {msg}")


def container(doc):
    spec = doc["spec"]["template"]["spec"]
    (c,) = spec["containers"]
    return c["command"] + c.get("args", []), {e["name"]: str(e["value"]) for e in c["env"]}


def main():
    docs = list(yaml.safe_load_all((HERE / "montecarlo-indexed-job.yaml").read_text()))
    job = next(d for d in docs if d["kind"] == "Job")
    (merge_job,) = yaml.safe_load_all((HERE / "merge-job.yaml").read_text())
    js = job["spec"]
    if js.get("completionMode") != "Indexed":
        die("the Job is not completionMode: Indexed")
    n = js["completions"]
    cmd, env = container(job)
    merge_cmd, merge_env = container(merge_job)
    if int(env["SHARDS"]) != n or int(merge_env["SHARDS"]) != n:
        die(f"SHARDS ({env['SHARDS']}, merge {merge_env['SHARDS']}) must equal completions ({n})")

    dtras = shutil.which(os.environ.get("DTRAS_BIN", "dtras")) or die("no dtras: set DTRAS_BIN")
    work = Path(os.environ.get("WORK") or tempfile.mkdtemp(prefix="dtras-k8s."))
    data, bin_dir = work / "data", work / "bin"
    data.mkdir(parents=True, exist_ok=False)
    bin_dir.mkdir()
    (bin_dir / "dtras").symlink_to(Path(dtras).resolve())
    (bin_dir / "dtras-merge").symlink_to(REPO / "deploy/slurm/merge.sh")
    local = {
        "DATA": str(data),
        "PATH": f"{bin_dir}:{os.environ['PATH']}",
        "SCENARIO": env["SCENARIO"].replace("/opt/dtras", str(REPO), 1),
    }
    if "DRAWS" in os.environ:
        local["DRAWS"] = os.environ["DRAWS"]
    pod_env = {**os.environ, **env, **local}
    draws = pod_env["DRAWS"]
    print(f"{n} pods of: {' '.join(cmd[:2])} {cmd[2].strip()!r}")
    print(f"  env SHARDS={n} DRAWS={draws} SCENARIO={local['SCENARIO']} DATA={data}")

    t0 = time.monotonic()
    pods = [subprocess.Popen(cmd, env={**pod_env, "JOB_COMPLETION_INDEX": str(k)}) for k in range(n)]
    if any(p.wait() != 0 for p in pods):
        die("a pod's command failed")
    if subprocess.run(merge_cmd, env={**os.environ, **merge_env, **local}).returncode != 0:
        die("the merge job's command failed")
    t1 = time.monotonic()
    one = work / "unsharded.csv"
    subprocess.run([dtras, "montecarlo", local["SCENARIO"], "--draws", draws, "--out", str(one)], check=True)
    t2 = time.monotonic()

    merged = data / "montecarlo.csv"
    print(f"pods + merge {t1 - t0:.1f} s, unsharded {t2 - t1:.1f} s; parts:",
          " ".join(f"{p.name}={p.stat().st_size}B" for p in sorted(data.glob("part_*.csv"))))
    print(f"merged {merged.stat().st_size} bytes, unsharded {one.stat().st_size} bytes ({work})")
    if merged.read_bytes() == one.read_bytes():
        print(f"PASS: the {n} pods' command lines merged = unsharded run, byte for byte")
    else:
        print("FAIL: merged CSV differs from the unsharded run")
        sys.exit(1)


if __name__ == "__main__":
    main()
