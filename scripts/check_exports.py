#!/usr/bin/env python3
"""Loads orthotact exports with the tools they are made for and prints what those tools see.

    python3 scripts/check_exports.py DIR_LIBEMG DIR_XDF

DIR_LIBEMG is a `sessions export --format libemg` folder: it is read with LibEMG's
OfflineDataHandler and the RegexFilters from its collection_details.json. DIR_XDF holds the
`.xdf` of `sessions export --format xdf`: it is read with pyxdf.load_xdf. Exits non-zero when
either disagrees with what the export says it wrote.

Needs `pip install libemg pyxdf` (e.g. in a venv: python3 -m venv /tmp/libemgenv).
"""

import glob
import json
import os
import sys

import numpy as np


def check_libemg(folder):
    from libemg.data_handler import OfflineDataHandler, RegexFilter

    with open(os.path.join(folder, "collection_details.json")) as f:
        details = json.load(f)
    filters = [
        RegexFilter(left_bound=r["left_bound"], right_bound=r["right_bound"], values=r["values"],
                    description=r["description"])
        for r in details["regex_filters"]
    ]
    odh = OfflineDataHandler()
    odh.get_data(folder_location=folder, regex_filters=filters)
    problems = []
    print(f"libemg: {len(odh.data)} files, channels {sorted({d.shape[1] for d in odh.data})}, "
          f"{sum(d.shape[0] for d in odh.data)} samples, rate {details['sampling_rate']} Hz")
    if len(odh.data) != len(details["files"]):
        problems.append(f"LibEMG loaded {len(odh.data)} files, collection_details lists {len(details['files'])}")
    by_class = {}
    for data, classes, reps in zip(odh.data, odh.classes, odh.reps):
        c = int(classes[0, 0])
        by_class.setdefault(c, []).append((int(reps[0, 0]), data.shape[0]))
        if data.shape[1] != details["num_channels"]:
            problems.append(f"a file of class {c} has {data.shape[1]} channels")
    for c in sorted(by_class):
        reps = sorted(r for r, _ in by_class[c])
        samples = sum(n for _, n in by_class[c])
        name = details["class_map"][str(c)]
        print(f"  class {c} ({name}): {len(reps)} reps {reps[0]}..{reps[-1]}, {samples} samples")
        if reps != list(range(len(reps))):
            problems.append(f"class {c}: reps are not 0..{len(reps) - 1}: {reps}")
        listed = sum(f["samples"] for f in details["files"] if f["class"] == c)
        if listed != samples:
            problems.append(f"class {c}: LibEMG read {samples} samples, collection_details lists {listed}")
    windows, meta = odh.parse_windows(50, 10)
    print(f"  parse_windows(50, 10): {windows.shape[0]} windows of {windows.shape[1]} channels x {windows.shape[2]} "
          f"samples, classes {sorted(set(meta['classes'].tolist()))}")
    return problems


def check_xdf(folder):
    import pyxdf

    problems = []
    files = sorted(glob.glob(os.path.join(folder, "*.xdf")))
    if len(files) != 1:
        return [f"expected one .xdf in {folder}, found {len(files)}"]
    streams, header = pyxdf.load_xdf(files[0])
    print(f"xdf: {os.path.basename(files[0])}: {len(streams)} streams, header {header['info'].get('version')}")
    for s in streams:
        info = s["info"]
        n = len(s["time_stamps"])
        kind = info["type"][0]
        footer = s.get("footer", {}).get("info", {})
        count = int(footer.get("sample_count", ["-1"])[0])
        span = (f"{s['time_stamps'][0]:.2f}..{s['time_stamps'][-1]:.2f} s" if n else "empty")
        print(f"  stream {info['stream_id']} {info['name'][0]!r} type {kind}: {n} samples, "
              f"{info['channel_count'][0]} channels {info['channel_format'][0]}, nominal {info['nominal_srate'][0]} Hz, "
              f"{span}, footer count {count}")
        if n != count:
            problems.append(f"stream {kind}: {n} samples read, footer says {count}")
        if kind == "EMG":
            labels = [c["label"][0] for c in info["desc"][0]["channels"][0]["channel"]]
            data = np.asarray(s["time_series"])
            print(f"    channels {labels}, values {data.min():.0f}..{data.max():.0f}, "
                  f"effective rate {info['effective_srate']:.1f} Hz")
            if labels != [f"emg{i}" for i in range(8)]:
                problems.append(f"EMG channel labels {labels}")
        if kind == "Markers":
            texts = [m[0] for m in s["time_series"]]
            kinds = {}
            for t in texts:
                kinds[t.split(":")[0]] = kinds.get(t.split(":")[0], 0) + 1
            print(f"    markers by kind {kinds}, first {texts[:3]}")
    if sorted(s["info"]["type"][0] for s in streams) != ["EMG", "Markers"]:
        problems.append("expected one EMG and one Markers stream")
    return problems


def main():
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    problems = check_libemg(sys.argv[1]) + check_xdf(sys.argv[2])
    for p in problems:
        print(f"PROBLEM: {p}")
    print("ok" if not problems else f"{len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
