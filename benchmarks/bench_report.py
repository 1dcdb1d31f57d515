"""Time ``sourceseek report`` and ``sourceseek report --quick`` end to end.

Each run is a fresh process (start-up included) writing into a temporary
folder, with ``--fresh`` so that no section is reused from the section cache
(a second, cached run is timed too: what a user sees when nothing changed).
The report is still growing: this measures whatever it holds when run. Targets
(issue 9): the full report under 2 minutes, the quick one under 60 s.

Usage: ``python benchmarks/bench_report.py [--skip-full] [--json FILE]``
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
from pathlib import Path
from typing import Any

TARGETS = {"quick": 60.0, "full": 120.0}


def run_report(args: list[str], out: Path) -> dict:
    cmd = [sys.executable, "-m", "sourceseek.cli", "report", "--out", str(out), *args]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    files = sum(1 for p in out.rglob("*") if p.is_file()) if out.is_dir() else 0
    return {"command": " ".join(["sourceseek", "report", *args]), "wall_s": round(wall, 2),
            "exit_status": proc.returncode, "files": files,
            "stderr_tail": proc.stderr.strip().splitlines()[-3:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-full", action="store_true", help="time the quick report only")
    ap.add_argument("--json", metavar="FILE", help="also write the timings as JSON")
    opts = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        kinds = ["quick"] if opts.skip_full else ["quick", "full"]
        for kind in kinds:
            base = ["--no-pdf"] + (["--quick"] if kind == "quick" else [])
            out = Path(tmp) / kind
            fresh = run_report([*base, "--fresh"], out)
            cached = run_report(base, out)
            rows.append((kind, fresh, cached))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    print(f"{'report':8s} {'fresh [s]':>10s} {'cached [s]':>11s} {'target [s]':>11s}  status")
    result: dict[str, dict[str, Any]] = {}
    for kind, fresh, cached in rows:
        ok = fresh["exit_status"] == 0 and cached["exit_status"] == 0
        met = fresh["wall_s"] <= TARGETS[kind]
        print(f"{kind:8s} {fresh['wall_s']:10.1f} {cached['wall_s']:11.1f} "
              f"{TARGETS[kind]:11.0f}  {'ok' if ok else 'FAILED'}"
              f"{'' if met else ' (over target)'}; {fresh['files']} files")
        if not ok:
            for line in fresh["stderr_tail"] + cached["stderr_tail"]:
                print(f"    {line}")
        result[kind] = {"fresh": fresh, "cached": cached, "target_s": TARGETS[kind]}
    if opts.json:
        Path(opts.json).write_text(json.dumps(result, indent=2) + "\n")
    line = " ".join(f"report_{k}_s={result[k]['fresh']['wall_s']}" for k in result)
    print(line)
    return 0 if all(r["fresh"]["exit_status"] == 0 for r in result.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
