"""Time ``sourceseek report`` and ``sourceseek report --quick`` end to end.

Each run is a fresh process (start-up included) writing into a temporary
folder, with ``--fresh`` so that no section is reused from the section cache
(a second, cached run is timed too: what a user sees when nothing changed).
The report is still growing: this measures whatever it holds when run. Targets
(issue 9): the full report under 2 minutes, the quick one under 60 s.

With ``--baseline REV`` the same fresh reports are also built by the commit REV,
side by side in the same run on the same machine: REV is checked out into a
temporary ``git worktree`` and run with ``PYTHONPATH`` at its ``src`` (the working
tree is run with ``PYTHONPATH`` at this checkout's ``src``), the two alternating
run by run so that a change in the machine's load falls on both alike; the table
then gives both times and their ratio (working tree / baseline; issue 17: at most
0.5 for the full report). ``--keep DIR`` keeps the report folders (``DIR/KIND-SIDE``)
to compare their ``results.json``.

Usage: ``python benchmarks/bench_report.py [--skip-full] [--json FILE]
[--baseline REV [--repeat N] [--keep DIR]]``
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

TARGETS = {"quick": 60.0, "full": 120.0}
#: Largest ratio (working tree / baseline) of the fresh reports' times (issue 17).
RATIO_TARGETS = {"full": 0.5}
#: The repository this benchmark belongs to (its ``src`` is the working tree's package).
REPO = Path(__file__).resolve().parent.parent


def run_report(args: list[str], out: Path, *, src: Path | None = None) -> dict:
    """One ``sourceseek report`` in a fresh process; `src` is put first on PYTHONPATH."""
    cmd = [sys.executable, "-m", "sourceseek.cli", "report", "--out", str(out), *args]
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(src), *filter(None, [env.get("PYTHONPATH")])])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    # the baseline's package must not be shadowed by the working tree's folder
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env,
                          cwd=tempfile.gettempdir() if src is not None else None)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU time of the report and of its worker processes (every descendant waited for)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    files = sum(1 for p in out.rglob("*") if p.is_file()) if out.is_dir() else 0
    return {"command": " ".join(["sourceseek", "report", *args]), "wall_s": round(wall, 2),
            "cpu_s": round(cpu, 2), "exit_status": proc.returncode, "files": files,
            "stderr_tail": proc.stderr.strip().splitlines()[-3:],
            "sections": _section_times(proc.stderr)}


def _section_times(stderr: str) -> dict[str, float]:
    """The per-section times the report prints (``ID  T s  (module)``)."""
    out = {}
    for line in stderr.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[2] == "s" and parts[0].isidentifier():
            try:
                out[parts[0]] = float(parts[1])
            except ValueError:
                continue
    return out


@contextlib.contextmanager
def baseline_checkout(rev: str) -> Iterator[tuple[Path, str]]:
    """A temporary ``git worktree`` of `rev` (removed afterwards): its folder and commit."""
    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--verify", f"{rev}^{{commit}}"],
                            capture_output=True, text=True, check=False)
    if commit.returncode != 0:
        raise SystemExit(f"bench_report: unknown revision {rev!r}: {commit.stderr.strip()}")
    sha = commit.stdout.strip()
    tmp = Path(tempfile.mkdtemp(prefix="bench-report-base-"))
    tree = tmp / "tree"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "--quiet", str(tree),
                    sha], check=True)
    try:
        yield tree, sha
    finally:
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)],
                       capture_output=True, check=False)
        shutil.rmtree(tmp, ignore_errors=True)


def _plain(kinds: list[str], tmp: Path) -> list[tuple[str, dict, dict]]:
    rows = []
    for kind in kinds:
        base = ["--no-pdf"] + (["--quick"] if kind == "quick" else [])
        out = tmp / kind
        fresh = run_report([*base, "--fresh"], out)
        cached = run_report(base, out)
        rows.append((kind, fresh, cached))
    return rows


def _side_by_side(kinds: list[str], tmp: Path, base_src: Path, repeat: int,
                  keep: Path | None) -> dict[str, dict[str, list[dict]]]:
    """Fresh reports of the baseline and of the working tree, alternating, `repeat` each."""
    runs: dict[str, dict[str, list[dict]]] = {}
    for kind in kinds:
        args = ["--no-pdf", "--fresh"] + (["--quick"] if kind == "quick" else [])
        runs[kind] = {"baseline": [], "working": []}
        for i in range(repeat):
            order = ("baseline", "working") if i % 2 == 0 else ("working", "baseline")
            for side in order:
                out = (keep if keep is not None else tmp) / f"{kind}-{side}"
                if out.exists() and keep is not None and i > 0:
                    shutil.rmtree(out)
                src = base_src if side == "baseline" else REPO / "src"
                runs[kind][side].append(run_report(args, out, src=src))
    return runs


def _print_plain(rows) -> dict[str, dict[str, Any]]:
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
    return result


def _print_side_by_side(runs, sha: str) -> dict[str, dict[str, Any]]:
    print(f"baseline: {sha[:12]} (temporary worktree); working tree: {REPO}")
    print("wall-clock times (the fastest run of each side); CPU: user + system time of the "
          "report and its workers, which another load on the machine disturbs less")
    print(f"{'report':8s} {'baseline [s]':>13s} {'working [s]':>12s} {'ratio':>7s} "
          f"{'target':>7s}  status   {'CPU base [s]':>12s} {'CPU work [s]':>12s} "
          f"{'CPU ratio':>9s}")
    result: dict[str, dict[str, Any]] = {}
    for kind, sides in runs.items():
        best = {s: min(r["wall_s"] for r in sides[s]) for s in sides}
        cpu = {s: min(r["cpu_s"] for r in sides[s]) for s in sides}
        cpu_ratio = cpu["working"] / cpu["baseline"] if cpu["baseline"] > 0 else float("nan")
        ok = all(r["exit_status"] == 0 for s in sides.values() for r in s)
        ratio = best["working"] / best["baseline"] if best["baseline"] > 0 else float("nan")
        target = RATIO_TARGETS.get(kind)
        met = target is None or ratio <= target
        print(f"{kind:8s} {best['baseline']:13.1f} {best['working']:12.1f} {ratio:7.2f} "
              f"{'' if target is None else f'{target:g}':>7s}  {'ok' if ok else 'FAILED'}"
              f"{'' if met else ' (over target)'}   {cpu['baseline']:12.1f} "
              f"{cpu['working']:12.1f} {cpu_ratio:9.2f}")
        if not ok:
            for s in sides.values():
                for r in s:
                    for line in r["stderr_tail"]:
                        print(f"    {line}")
        secs = sorted({k for s in sides.values() for r in s for k in r["sections"]})
        for sec in secs:
            b = min((r["sections"].get(sec, float("nan")) for r in sides["baseline"]),
                    default=float("nan"))
            w = min((r["sections"].get(sec, float("nan")) for r in sides["working"]),
                    default=float("nan"))
            print(f"    {sec:24s} {b:9.1f} {w:12.1f}")
        result[kind] = {"baseline": sides["baseline"], "working": sides["working"],
                        "baseline_s": best["baseline"], "working_s": best["working"],
                        "ratio": round(ratio, 3), "ratio_target": target,
                        "baseline_cpu_s": cpu["baseline"], "working_cpu_s": cpu["working"],
                        "cpu_ratio": round(cpu_ratio, 3)}
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-full", action="store_true", help="time the quick report only")
    ap.add_argument("--json", metavar="FILE", help="also write the timings as JSON")
    ap.add_argument("--baseline", metavar="REV",
                    help="also build the fresh reports with commit REV (a temporary git "
                         "worktree) and print both times and their ratio")
    ap.add_argument("--repeat", type=int, default=1, metavar="N",
                    help="with --baseline: fresh runs per side (the fastest counts)")
    ap.add_argument("--keep", metavar="DIR",
                    help="with --baseline: keep the report folders in DIR (KIND-baseline, "
                         "KIND-working)")
    opts = ap.parse_args()
    if opts.repeat < 1:
        ap.error("--repeat must be at least 1")
    if (opts.keep or opts.repeat != 1) and not opts.baseline:
        ap.error("--keep and --repeat go with --baseline")
    kinds = ["quick"] if opts.skip_full else ["quick", "full"]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        if opts.baseline:
            keep = Path(opts.keep).resolve() if opts.keep else None
            if keep is not None:
                keep.mkdir(parents=True, exist_ok=True)
            with baseline_checkout(opts.baseline) as (tree, sha):
                runs = _side_by_side(kinds, tmp, tree / "src", opts.repeat, keep)
            result = _print_side_by_side(runs, sha)
            line = " ".join(f"report_{k}_s={result[k]['working_s']} "
                            f"baseline_{k}_s={result[k]['baseline_s']} "
                            f"ratio_{k}={result[k]['ratio']} "
                            f"cpu_ratio_{k}={result[k]['cpu_ratio']}" for k in result)
            status = all(r["exit_status"] == 0 for k in result
                         for s in ("baseline", "working") for r in result[k][s])
        else:
            result = _print_plain(_plain(kinds, tmp))
            line = " ".join(f"report_{k}_s={result[k]['fresh']['wall_s']}" for k in result)
            status = all(r["fresh"]["exit_status"] == 0 for r in result.values())
    if opts.json:
        Path(opts.json).write_text(json.dumps(result, indent=2) + "\n")
    print(line)
    return 0 if status else 1


if __name__ == "__main__":
    sys.exit(main())
