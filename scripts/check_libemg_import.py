#!/usr/bin/env python3
"""`import --format libemg` checked against LibEMG's own loader, on a generated collection.

    python3 scripts/check_libemg_import.py --orthotact target/debug/orthotact

Writes a collection in LibEMG's own layout (4 classes × 3 reps, `R_<rep>_C_<class>_EMG.csv`,
headerless rows of 8 signed floats, and a collection_details.json), loads it with LibEMG's
OfflineDataHandler and RegexFilters, imports it with orthotact into a scratch store, and checks
that every (class, rep) holds the same samples in both (orthotact keeps EMG as 32-bit floats, so
LibEMG's values are compared after the same rounding). Exits non-zero on any difference.

Needs `pip install libemg` (scripts/bench_intent.sh's venv has it:
$ORTHOTACT_CACHE/bench-venv/bin/python).
"""
import argparse
import contextlib
import csv
import io
import json
import pathlib
import re
import subprocess
import sys
import tempfile

import numpy as np

with contextlib.redirect_stdout(io.StringIO()):
    from libemg.data_handler import OfflineDataHandler, RegexFilter

CLASSES, REPS, CHANNELS, RATE = 4, 3, 8, 200


def write_collection(folder):
    rng = np.random.default_rng(19)
    for rep in range(REPS):
        for cls in range(CLASSES):
            n = int(rng.integers(40, 90))
            data = np.round(rng.normal(0, 20, size=(n, CHANNELS)) + 30 * (np.arange(CHANNELS) == cls), 3)
            np.savetxt(folder / f"R_{rep}_C_{cls}_EMG.csv", data, delimiter=",", fmt="%.3f")
    details = {"num_motions": CLASSES, "num_reps": REPS, "classes": ["rest", "fist", "pinch", "point"],
               "class_map": {"0": "rest", "1": "fist", "2": "pinch", "3": "point"}, "sampling_rate": RATE}
    (folder / "collection_details.json").write_text(json.dumps(details))


def libemg_view(folder):
    filters = [
        RegexFilter(left_bound="C_", right_bound="_EMG", values=[str(c) for c in range(CLASSES)], description="classes"),
        RegexFilter(left_bound="R_", right_bound="_C", values=[str(r) for r in range(REPS)], description="reps"),
    ]
    odh = OfflineDataHandler()
    odh.get_data(folder_location=str(folder) + "/", regex_filters=filters, delimiter=",")
    view = {}
    for data, classes, reps in zip(odh.data, odh.classes, odh.reps):
        view[(int(classes[0][0]), int(reps[0][0]))] = np.asarray(data, dtype=np.float32)
    return view


def orthotact_view(binary, folder, store):
    out = subprocess.run([binary, "--data-dir", str(store), "import", "--format", "libemg", "--subject", "p1", str(folder)],
                         capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"orthotact import failed: {out.stderr.strip()}")
    session = next((store / "p1").iterdir())
    meta = json.loads((session / "session.json").read_text())
    view = {}
    for entry in meta["recordings"]:
        rep = int(re.match(r"R_(\d+)_C_", entry["source"]["name"]).group(1))
        with open(session / entry["file"]) as f:
            rows = list(csv.DictReader(f))
        labels = np.array([int(r["gt"]) for r in rows])
        emg = np.array([[float(r[f"emg{c}"]) for c in range(CHANNELS)] for r in rows], dtype=np.float32)
        for cls in np.unique(labels):
            view[(int(cls), rep)] = emg[labels == cls]
    return meta, view


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--orthotact", required=True, help="the orthotact binary")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        folder = tmp / "collection"
        folder.mkdir()
        write_collection(folder)
        theirs = libemg_view(folder)
        meta, ours = orthotact_view(args.orthotact, folder, tmp / "store")
    problems = []
    if sorted(theirs) != sorted(ours):
        problems.append(f"(class, rep) pairs differ: LibEMG {sorted(theirs)}, orthotact {sorted(ours)}")
    for key in sorted(set(theirs) & set(ours)):
        a, b = theirs[key], ours[key]
        if a.shape != b.shape:
            problems.append(f"class {key[0]} rep {key[1]}: LibEMG {a.shape}, orthotact {b.shape}")
        elif not np.array_equal(a, b):
            problems.append(f"class {key[0]} rep {key[1]}: values differ by up to {np.abs(a - b).max():g}")
    if meta.get("classes") != ["rest", "fist", "pinch", "point"]:
        problems.append(f"class names {meta.get('classes')}")
    samples = sum(v.shape[0] for v in theirs.values())
    print(f"LibEMG: {len(theirs)} files, {samples} samples; orthotact: {len(meta['recordings'])} recordings "
          f"(one per rep), {sum(v.shape[0] for v in ours.values())} samples, classes {meta.get('classes')}")
    if problems:
        print("DISAGREEMENT:\n  " + "\n  ".join(problems))
        sys.exit(1)
    print("agreement: every (class, rep) holds the same samples in LibEMG and in orthotact")


if __name__ == "__main__":
    main()
