"""Benchmarks of the Python package (run by hand: python python/benches/benchmark.py).

1. driftlab.allantools.oadev against allantools.oadev on 1e6 samples, octave taus, in this
   process, alternating the two, phase and frequency data;
2. driftlab.wavelet_variance on 1e6 samples;
3. the overhead of the Python calls over the Rust functions they wrap: the same series as
   `cargo bench --locked -p driftlab-core --bench python_calls` (simulated with the same
   model and seed), whose medians are passed as arguments:
   python benchmark.py --rust-wv-ms 31.2 --rust-oadev-ms 9.8 --rust-allan-ms 12.0

Medians (min, max) of RUNS runs; wall time and the process CPU time beside it.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import driftlab
import driftlab.allantools as dat

RUNS = 9
N = 1_000_000
# The series of crates/driftlab-core/benches/python_calls.rs (and benches/characterise.rs).
MODEL = "WN(N=1e-3)+GM(beta=0.01, sigma=1e-3)+RW(K=1e-5)"


def timed(f, runs=RUNS):
    wall, cpu = [], []
    for _ in range(runs):
        w0, c0 = time.perf_counter(), time.process_time()
        f()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return wall, cpu


def show(label, wall, cpu):
    print(f"{label:<58} median {statistics.median(wall) * 1e3:8.2f} ms wall "
          f"(min {min(wall) * 1e3:.2f}, max {max(wall) * 1e3:.2f}), "
          f"{statistics.median(cpu) * 1e3:8.2f} ms CPU")
    return statistics.median(wall)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rust-wv-ms", type=float)
    parser.add_argument("--rust-oadev-ms", type=float)
    parser.add_argument("--rust-allan-ms", type=float)
    args = parser.parse_args()
    x = driftlab.simulate(MODEL, N, 100.0, seed=1)
    print(f"{N} samples, {RUNS} runs each")

    try:
        import allantools
    except ImportError:
        allantools = None
    for data_type in ("freq", "phase"):
        if allantools is None:
            print("allantools not installed: no comparison")
            break
        ours_w, ours_c, theirs_w, theirs_c = [], [], [], []
        for _ in range(RUNS):  # alternate, so both see the same machine load
            w, c = timed(lambda: dat.oadev(x, rate=100.0, data_type=data_type), 1)
            ours_w += w
            ours_c += c
            w, c = timed(lambda: allantools.oadev(x, rate=100.0, data_type=data_type), 1)
            theirs_w += w
            theirs_c += c
        a = show(f"driftlab.allantools.oadev, octave, {data_type}", ours_w, ours_c)
        b = show(f"allantools.oadev, octave, {data_type}", theirs_w, theirs_c)
        print(f"  ratio allantools / driftlab: {b / a:.1f}× wall, "
              f"{statistics.median(theirs_c) / statistics.median(ours_c):.1f}× CPU")

    wv = show("driftlab.wavelet_variance (classical, all levels)",
              *timed(lambda: driftlab.wavelet_variance(x, 100.0)))
    av = show("driftlab.allan (octave, EDF intervals, terms)", *timed(lambda: driftlab.allan(x, 100.0)))
    oa = show("driftlab.allantools.oadev (freq, octave)",
              *timed(lambda: dat.oadev(x, rate=100.0, data_type="freq")))
    for label, py, rust in (("wavelet_variance", wv, args.rust_wv_ms),
                            ("allan", av, args.rust_allan_ms),
                            ("allantools.oadev", oa, args.rust_oadev_ms)):
        if rust:
            print(f"  overhead of {label} over the Rust function: "
                  f"{(py * 1e3 / rust - 1) * 100:+.1f} %")


if __name__ == "__main__":
    main()
