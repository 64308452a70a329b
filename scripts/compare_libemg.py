#!/usr/bin/env python3
"""LibEMG + scikit-learn on the data `cargo bench --bench intent` wrote, side by side with orthotact.

Reads DIR/recording.csv (label, e1..e8: the simulated 90-minute recording), DIR/rust_intent.json
(orthotact's timings) and orthotact's features and predictions (raw little-endian arrays), then
times the same tasks with LibEMG and scikit-learn, checks both compute the same numbers, and prints
one table. Run through scripts/bench_intent.sh, which sets up the venv (libemg, scikit-learn):

    python scripts/compare_libemg.py --data target/bench-intent [--rustc "rustc 1.x"]

Timing: time.perf_counter, best of 5, or of 3 when one run takes over 2 s, or a single run over
60 s (the bench binary's rule for orthotact's side).

The stride-1 part (every 200-sample window: get_windows(emg, 200, 1), Hudgins's features, LDA fit
and predict_proba) runs in a child process of this script, so its peak RSS is its own: the
high-water mark is reset through /proc/self/clear_refs once the recording is loaded, as the bench
does. Its windows and features run once (tens of seconds and gigabytes: a second run would double
the peak while the first's arrays are alive). The child runs under an address-space limit a
little below the machine's available memory, so a data set that does not fit fails with a
MemoryError, reported as such, rather than waking the OOM killer.
"""
import argparse
import contextlib
import io
import json
import os
import pathlib
import platform
import resource
import subprocess
import sys
import time

import numpy as np
import sklearn
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

# LibEMG's package import pulls in its streamers and GUI, which print about missing devices.
with contextlib.redirect_stdout(io.StringIO()):
    import libemg
    from libemg.feature_extractor import FeatureExtractor
    from libemg.utils import get_windows

# Features whose definitions orthotact documents as departing from LibEMG's Python (it follows
# LibEMG's MATLAB reference there): AR by Yule-Walker, not Burg; CC by the reference recursion.
DOCUMENTED = {
    "AR": "Yule-Walker (MATLAB reference), LibEMG uses Burg",
    "CC": "from AR, reference recursion",
}
# A feature agrees when every value is within this relative difference.
FEATURE_TOLERANCE = 1e-6
LIVE_CALLS = 5000


def best_of(f):
    """(best seconds, runs, last result) by the rule in the module doc."""
    start = time.perf_counter()
    out = f()
    best = time.perf_counter() - start
    runs = 1 if best > 60 else 3 if best > 2 else 5
    for _ in range(runs - 1):
        start = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - start)
    return best, runs, out


def relative_differences(ours, theirs):
    """|a - b| / max(|a|, |b|) per value; 0 where both are NaN or the same infinity."""
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.abs(ours - theirs)
        rel = d / np.maximum(np.maximum(np.abs(ours), np.abs(theirs)), 1e-300)
    same = (ours == theirs) | (np.isnan(ours) & np.isnan(theirs))
    rel[same] = 0.0
    rel[np.isnan(rel)] = np.inf
    return rel


def feature_agreement(rust, libemg_values, names, values_per_channel, channels):
    """Per feature: (name, max and median relative difference, values over the tolerance, values)."""
    rows, col = [], 0
    for name, k in zip(names, values_per_channel):
        width = k * channels
        rel = relative_differences(rust[:, col : col + width], libemg_values[:, col : col + width])
        rows.append((name, float(rel.max()), float(np.median(rel)), int((rel > FEATURE_TOLERANCE).sum()), rel.size))
        col += width
    return rows


def live_latency(lda, x):
    """Wall time of predict_proba on one row, the per-decision cost of a Python live loop."""
    times = np.empty(LIVE_CALLS)
    for i in range(LIVE_CALLS):
        row = x[i : i + 1]
        start = time.perf_counter_ns()
        lda.predict_proba(row)
        times[i] = (time.perf_counter_ns() - start) / 1e3
    times.sort()
    at = lambda q: float(times[int(round((len(times) - 1) * q))])
    return {"count": LIVE_CALLS, "p50_us": at(0.5), "p99_us": at(0.99), "max_us": float(times[-1])}


def human(seconds):
    if seconds >= 1:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.1f} ms"
    return f"{seconds * 1e6:.1f} µs"


def ratio(python_s, rust_s):
    """How many times faster orthotact is; two significant digits below 1 (slower)."""
    r = python_s / rust_s
    return f"{r:.1f}×" if r >= 1 else f"{r:.2g}×"


def machine():
    model = "unknown CPU"
    with contextlib.suppress(OSError):
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return f"{len(os.sched_getaffinity(0))} cores (nproc), {model}"


def peak_rss_mib():
    """VmHWM of this process in MiB (since the last reset_peak_rss), None off Linux."""
    with contextlib.suppress(OSError, ValueError):
        for line in pathlib.Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return None


def reset_peak_rss():
    with contextlib.suppress(OSError):
        pathlib.Path("/proc/self/clear_refs").write_text("5")
        return True
    return False


def mem_available_bytes():
    for line in pathlib.Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemAvailable:"):
            return int(line.split()[1]) * 1024
    return None


def stride1_child(data_dir):
    """The stride-1 part, in the child: prints its JSON on stdout."""
    meta = json.loads((data_dir / "rust_intent.json").read_text())
    spec = meta["stride1"]
    table = np.loadtxt(data_dir / "recording.csv", delimiter=",", skiprows=1, dtype=np.float64)
    labels, emg = table[:, 0].astype(np.int64), table[:, 1:9]
    del table
    reset = reset_peak_rss()
    fe = FeatureExtractor()
    start = time.perf_counter()
    windows = get_windows(emg, spec["window"], 1)
    windows_s = time.perf_counter() - start
    start = time.perf_counter()
    x = fe.extract_features(spec["names"], windows, array=True)
    features_s = time.perf_counter() - start
    del windows
    y = labels[spec["window"] - 1 :]
    fit_s, _, lda = best_of(lambda: LinearDiscriminantAnalysis(solver="lsqr").fit(x, y))
    proba_s, _, proba = best_of(lambda: lda.predict_proba(x))
    peak = peak_rss_mib() if reset else None
    rust_pred = np.fromfile(data_dir / "rust_stride1_pred.u8", dtype=np.uint8)
    head = spec["checked_windows"]
    rust_head = np.fromfile(data_dir / "rust_stride1_features_head.f64", dtype="<f8").reshape(head, spec["columns"])
    rel = relative_differences(rust_head, x[:head])
    print(
        json.dumps(
            {
                "windows": len(x), "windows_s": windows_s, "features_s": features_s, "fit_s": fit_s,
                "predict_proba_s": proba_s, "total_s": windows_s + features_s + fit_s + proba_s,
                "peak_rss_mib": peak, "prediction_match": float((rust_pred == proba.argmax(axis=1)).mean()),
                "feature_max_rel": float(rel.max()),
            }
        )
    )


def run_stride1(data_dir):
    """The child's JSON, or {"error": why} when it could not finish."""
    available = mem_available_bytes()
    limit = None if available is None else int(available * 0.95)

    def limit_memory():
        if limit is not None:
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    child = subprocess.run(
        [sys.executable, __file__, "--data", str(data_dir), "--stride1-child"],
        capture_output=True, text=True, preexec_fn=limit_memory,
    )
    if child.returncode != 0:
        tail = (child.stderr.strip().splitlines() or ["(no output)"])[-1]
        gib = f"{limit / 2**30:.1f} GiB" if limit else "no limit"
        return {"error": f"exit {child.returncode} under an address-space limit of {gib}: {tail}"}
    return json.loads(child.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, type=pathlib.Path, help="folder the bench wrote to")
    parser.add_argument("--rustc", default="", help="rustc --version, for the versions line")
    parser.add_argument("--stride1-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    data_dir = args.data
    if args.stride1_child:
        return stride1_child(data_dir)

    meta_path = data_dir / "rust_intent.json"
    if not meta_path.exists():
        sys.exit(f"{meta_path}: missing; run `ORTHOTACT_BENCH_OUT={data_dir} cargo bench --bench intent` first")
    meta = json.loads(meta_path.read_text())
    stride1 = run_stride1(data_dir)
    rec = meta["recording"]
    channels, n_windows = rec["channels"], rec["windows"]

    table = np.loadtxt(data_dir / "recording.csv", delimiter=",", skiprows=1, dtype=np.float64)
    labels = table[:, 0].astype(np.int64)
    emg = table[:, 1 : 1 + channels]
    if len(emg) != rec["samples"]:
        sys.exit(f"{data_dir / 'recording.csv'}: {len(emg)} samples, rust_intent.json says {rec['samples']}")

    windowing_s, _, windows = best_of(lambda: get_windows(emg, rec["window"], rec["increment"]))
    if windows.shape != (n_windows, channels, rec["window"]):
        sys.exit(f"get_windows gave {windows.shape}, orthotact {n_windows} windows")
    window_labels = labels[rec["window"] - 1 + rec["increment"] * np.arange(n_windows)]

    fe = FeatureExtractor()
    ours = {}  # task -> (seconds, runs)
    agreement = {}
    features = {}
    for key, task in [("htd_rms", "features_htd_rms"), ("common", "features_common")]:
        spec = meta["feature_sets"][key]
        missing = [n for n in spec["names"] if n not in fe.get_feature_list()]
        if missing:
            sys.exit(f"LibEMG {libemg_version()} lacks features {missing}")
        seconds, runs, values = best_of(lambda: fe.extract_features(spec["names"], windows, array=True))
        ours[task] = (seconds, runs)
        rust = np.fromfile(data_dir / f"rust_features_{key}.f64", dtype="<f8").reshape(n_windows, spec["columns"])
        if values.shape != rust.shape:
            sys.exit(f"{key}: LibEMG gave {values.shape}, orthotact {rust.shape}")
        agreement[key] = feature_agreement(rust, values, spec["names"], spec["values_per_channel"], channels)
        features[key] = values

    # Each feature alone over the first windows, as the bench did: where the full set's time goes.
    head = windows[: meta["feature_breakdown"]["windows"]]
    breakdown = {}
    for name in meta["feature_sets"]["common"]["names"]:
        breakdown[name] = best_of(lambda: fe.extract_features([name], head, array=True))[0]

    # LDA on the windowed HTD+RMS features, each side on its own features.
    x_windows = features["htd_rms"]
    seconds, runs, lda = best_of(lambda: LinearDiscriminantAnalysis(solver="lsqr").fit(x_windows, window_labels))
    ours["lda_windows_fit"] = (seconds, runs)
    seconds, runs, proba = best_of(lambda: lda.predict_proba(x_windows))
    ours["lda_windows_predict_proba"] = (seconds, runs)
    rust_proba = np.fromfile(data_dir / "rust_windows_proba.f64", dtype="<f8").reshape(n_windows, -1)
    window_match = float((rust_proba.argmax(axis=1) == proba.argmax(axis=1)).mean())
    proba_diff = float(np.abs(rust_proba - proba).max())

    # LDA on single time steps: orthotact's clip_scale, in f32 as there, then f64.
    x_steps = (np.clip(emg.astype(np.float32), 0, 1000) / np.float32(500) - np.float32(1)).astype(np.float64)
    seconds, runs, step_lda = best_of(lambda: LinearDiscriminantAnalysis(solver="lsqr").fit(x_steps, labels))
    ours["lda_steps_fit"] = (seconds, runs)
    seconds, runs, step_proba = best_of(lambda: step_lda.predict_proba(x_steps))
    ours["lda_steps_predict_proba"] = (seconds, runs)
    rust_steps = np.fromfile(data_dir / "rust_steps_pred.u8", dtype=np.uint8)
    step_match = float((rust_steps == step_proba.argmax(axis=1)).mean())

    live = live_latency(step_lda, x_steps)

    # ---- report ----
    print(f"machine: {machine()}")
    print(
        f"versions: python {platform.python_version()}, libemg {libemg_version()}, scikit-learn {sklearn.__version__}, "
        f"numpy {np.__version__}{', ' + args.rustc if args.rustc else ''}"
    )
    print(
        f"data: {rec['samples']:,} samples × {channels} channels at {rec['rate_hz']} Hz (simulated subject "
        f"{rec['subject']}), {n_windows:,} windows of {rec['window']} every {rec['increment']}; "
        f"LibEMG get_windows took {human(windowing_s)} (not in the rows below)"
    )
    print()
    rust_t = meta["timings"]
    common = meta["feature_sets"]["common"]
    rows = [
        ("features_htd_rms", f"features MAV ZC SSC WL RMS (HTD + RMS), {n_windows:,} windows"),
        ("features_common", f"features, all {len(common['names'])} shared with LibEMG, {n_windows:,} windows"),
        ("lda_windows_fit", f"LDA fit, {n_windows:,} windows × {x_windows.shape[1]} features"),
        ("lda_windows_predict_proba", f"LDA predict_proba, {n_windows:,} windows"),
        ("lda_steps_fit", f"LDA fit, {rec['samples']:,} time steps × {channels}"),
        ("lda_steps_predict_proba", f"LDA predict_proba, {rec['samples']:,} time steps"),
    ]
    print("| task | orthotact | LibEMG / scikit-learn | speed-up |")
    print("|---|---:|---:|---:|")
    for key, what in rows:
        r, p = rust_t[key]["best_s"], ours[key][0]
        print(f"| {what} | {human(r)} | {human(p)} | {ratio(p, r)} |")
    deciding = meta["live"]["deciding_push"]
    print(
        f"| one live decision, p50 / p99 (orthotact: the deciding `LivePipeline::push`, median filter included; "
        f"sklearn: `predict_proba` of one row only) | {deciding['p50_us']:.2f} / {deciding['p99_us']:.2f} µs "
        f"| {live['p50_us']:.1f} / {live['p99_us']:.1f} µs | {ratio(live['p50_us'], deciding['p50_us'])} |"
    )
    r1 = meta["stride1"]
    rss = lambda m: f"{m:,.0f} MiB" if m is not None else "unmeasured"
    if "error" in stride1:
        print(f"| stride 1: {r1['windows']:,} windows, Hudgins + LDA fit + predict_proba | {human(r1['total_s'])} | "
              f"did not finish: {stride1['error']} | — |")
    else:
        print(
            f"| stride 1: {r1['windows']:,} windows of {r1['window']}, Hudgins features + LDA fit + predict_proba "
            f"(LibEMG: get_windows {human(stride1['windows_s'])}, features {human(stride1['features_s'])}; "
            f"orthotact: features {human(r1['features_s'])}) | {human(r1['total_s'])} | {human(stride1['total_s'])} "
            f"| {ratio(stride1['total_s'], r1['total_s'])} |"
        )
        print(f"| stride 1: peak RSS | {rss(r1['peak_rss_mib'])} | {rss(stride1['peak_rss_mib'])} | "
              f"{ratio(stride1['peak_rss_mib'], r1['peak_rss_mib']) if r1['peak_rss_mib'] and stride1['peak_rss_mib'] else '—'} |")
    print()
    print("runs (orthotact / Python, best taken): " + ", ".join(f"{k} {rust_t[k]['runs']}/{ours[k][1]}" for k, _ in rows))
    any_push = meta["live"]["any_push"]
    print(
        f"live pipeline: deciding push p50 {deciding['p50_us']:.2f} µs, p99 {deciding['p99_us']:.2f} µs, "
        f"max {deciding['max_us']:.1f} µs over {deciding['count']:,} decisions; any push p99 "
        f"{any_push['p99_us']:.2f} µs over {any_push['count']:,}; target p99 < 1 ms: "
        f"{'met' if deciding['p99_us'] < 1000 else 'NOT met'}"
    )

    print()
    n_head = len(head)
    print(f"each feature alone, µs per window (best over the first {n_head:,} windows), slowest in orthotact first:")
    print("| feature | orthotact | LibEMG | speed-up |")
    print("|---|---:|---:|---:|")
    rust_breakdown = meta["feature_breakdown"]["best_s"]
    for name in sorted(breakdown, key=lambda n: -rust_breakdown[n]):
        r, p = rust_breakdown[name] / n_head * 1e6, breakdown[name] / n_head * 1e6
        print(f"| {name} | {r:.1f} | {p:.1f} | {ratio(p, r)} |")

    print()
    print(f"agreement (relative difference |a − b| / max(|a|, |b|); tolerance {FEATURE_TOLERANCE:g}):")
    failures = []
    for key in ["htd_rms", "common"]:
        worst = [r for r in agreement[key] if r[3] and r[0] not in DOCUMENTED]
        documented = [r for r in agreement[key] if r[0] in DOCUMENTED]
        agreeing = len(agreement[key]) - len(worst) - len(documented)
        overall = max((r[1] for r in agreement[key] if r[0] not in DOCUMENTED), default=0.0)
        print(
            f"  features {key}: {agreeing} of {len(agreement[key])} features agree on every value "
            f"(largest difference {overall:.1e})"
        )
        for name, top, median, over, size in worst:
            print(f"    {name}: {over:,} of {size:,} values over the tolerance, largest {top:.2e}, median {median:.2e}")
            failures.append(f"{key}/{name}")
        for name, top, median, over, size in documented:
            print(
                f"    {name}: median {median:.2e}, largest {top:.2e}, {over:,} of {size:,} over — "
                f"documented: {DOCUMENTED[name]}"
            )
    print(
        f"  LDA on windows: same prediction on {100 * window_match:.3f} % of {n_windows:,} windows, "
        f"largest probability difference {proba_diff:.1e}"
    )
    print(f"  LDA on time steps: same prediction on {100 * step_match:.3f} % of {rec['samples']:,} steps")
    if "error" not in stride1:
        print(
            f"  stride 1: features of the first {r1['checked_windows']:,} windows within "
            f"{stride1['feature_max_rel']:.1e}; same LDA prediction on {100 * stride1['prediction_match']:.3f} % "
            f"of {r1['windows']:,} windows"
        )

    (data_dir / "python_intent.json").write_text(
        json.dumps(
            {
                "timings": {k: {"best_s": s, "runs": n} for k, (s, n) in ours.items()},
                "feature_breakdown": {"windows": len(head), "best_s": breakdown},
                "live_predict_proba_one_row": live,
                "stride1": stride1,
                "agreement": {
                    "features": {k: [dict(zip(["name", "max_rel", "median_rel", "over", "values"], r)) for r in v] for k, v in agreement.items()},
                    "window_prediction_match": window_match,
                    "window_max_proba_diff": proba_diff,
                    "step_prediction_match": step_match,
                },
            },
            indent=1,
        )
    )
    if "error" not in stride1 and (stride1["prediction_match"] < 0.999 or stride1["feature_max_rel"] > FEATURE_TOLERANCE):
        failures.append("stride 1")
    if failures or window_match < 0.999 or step_match < 0.999:
        print(f"DISAGREEMENT: {', '.join(failures) or 'LDA predictions'}")
        sys.exit(1)


def libemg_version():
    from importlib.metadata import version

    return version("libemg")


if __name__ == "__main__":
    main()
