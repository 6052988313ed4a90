"""exobench from Python against the binary, on the same input, in one run
(`cargo bench --bench python` runs it; see benches/python.rs).

Each round times the binary (a process, as a lab's script runs it) and
the Python call, in alternating order, so the machine's drift falls on
both. Printed: min / median / max over the rounds and Python's median
over the binary's.

    python3 benches/python_vs_cli.py BIN STD ROUNDS LIBRARY_US SMALL...
"""

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import exobench


def timed(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def rounds(n, binary, python):
    b, p = [], []
    for i in range(n):
        pair = [(b, binary), (p, python)]
        for out, f in pair if i % 2 == 0 else reversed(pair):
            out.append(timed(f))
    return b, p


def show(what, b, p, budget=0.05):
    def mmm(x):
        return f"{min(x):.3f} / {statistics.median(x):.3f} / {max(x):.3f} s"

    ratio = statistics.median(p) / statistics.median(b)
    verdict = "within" if ratio <= 1 + budget else "beyond"
    print(f"{what}, binary: {mmm(b)} (min / median / max of {len(b)})")
    print(f"{what}, Python: {mmm(p)}")
    print(f"{what}: Python's median is {100 * (ratio - 1):+.1f} % of the binary's: {verdict} 5 %")


def main():
    exe, std, n, library_us = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    small = sys.argv[5:]
    print(f"exobench {exobench.__build__} (Python {sys.version.split()[0]})")
    runs = sorted(f for f in os.listdir(std) if f.endswith("_phase.csv"))
    tmp = tempfile.mkdtemp(prefix="exobench-python-bench-")
    try:
        # score: every run, every PI, the same files written.
        def fresh(name):
            d = os.path.join(tmp, name)
            shutil.rmtree(d, ignore_errors=True)
            return d

        b, p = rounds(
            n,
            lambda: subprocess.run([exe, "score", std, "--out", fresh("cli")], check=True, capture_output=True),
            lambda: exobench.score(std, out=fresh("py")),
        )
        show(f"score, {len(runs)} runs", b, p)

        # cv: the calibration trials (condition 01), the MLP, 5 folds each.
        calib = [r[: -len("_phase.csv")] for r in runs if "_cond_01_" in r]
        angles = [os.path.join(std, c + "_jointAngles.csv") for c in calib]
        events = [os.path.join(std, c + "_gaitEvents.yaml") for c in calib]
        args = [exe, "cv", "--json", "--estimator", "mlp"]
        for a, e in zip(angles, events):
            args += ["--angles", a, "--events", e]
        b, p = rounds(
            max(1, n // 2),
            lambda: subprocess.run(args, check=True, capture_output=True),
            lambda: exobench.cv(angles, events, estimator="mlp"),
        )
        show(f"cv, {len(calib)} calibration trials, mlp", b, p)

        # The call's overhead: one PI of a small trial, many times, against
        # the library's own time for it (measured in Rust, LIBRARY_US) and
        # the binary's process.
        name = "pi_phase_rmse"
        k = 300
        per = []
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(k):
                exobench.pi(name, small)
            per.append((time.perf_counter() - t) / k * 1e6)
        call_us = statistics.median(per)
        proc = [
            timed(lambda: subprocess.run([exe, "pi", name, *small, fresh("pi")], check=True, capture_output=True))
            for _ in range(20)
        ]
        trial = os.path.commonprefix([os.path.basename(s) for s in small]).rstrip("_")
        print(
            f"{name} of {trial} ({len(small)} files, medians): the library {library_us:.0f} µs, "
            f"from Python {call_us:.0f} µs (the call's overhead {call_us - library_us:.0f} µs), "
            f"the binary's process {1e6 * statistics.median(proc):.0f} µs"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
