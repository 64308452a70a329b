#!/usr/bin/env python3
"""Makes tests/fixtures/evaluate_lda_2022.json: scikit-learn's LinearDiscriminantAnalysis
(solver="lsqr") on the lab's 2022 recordings (../shared/data/myhand/2022) in the `self` scenario
of `orthotact evaluate`: per recording, the first relax-open-relax-close round trains, the rest
tests. Rows are the thesis's per-sample input (the 8 EMG channels clipped to [0, 1000] and scaled
to [-1, 1]). `tests/evaluate.rs` checks that orthotact's confusion matrices are the same and its
accuracies agree to 1e-6. Needs numpy and scikit-learn:

    python3 -m venv /tmp/skl && /tmp/skl/bin/pip install numpy scikit-learn
    /tmp/skl/bin/python scripts/make_evaluate_fixture.py
"""
import csv
import json
import pathlib

import numpy as np
import sklearn
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.metrics import confusion_matrix

root = pathlib.Path(__file__).resolve().parent.parent
data = root.parent / "shared" / "data" / "myhand" / "2022"


def first_round_end(labels):
    """The start of the fifth cue segment (relax, open, relax, close, then the next)."""
    segments = 1
    for i in range(1, len(labels)):
        if labels[i] != labels[i - 1]:
            segments += 1
            if segments == 5:
                return i
    return len(labels)


files = {}
for path in sorted(data.glob("*/*.csv")):
    with path.open() as f:
        rows = list(csv.DictReader(f))
    y = np.array([int(float(r["gt"])) for r in rows])
    emg = np.array([[float(r[f"emg{c}"]) for c in range(8)] for r in rows])
    x = np.clip(emg, 0, 1000) / 500.0 - 1.0
    end = first_round_end(list(y))
    lda = LinearDiscriminantAnalysis(solver="lsqr").fit(x[:end], y[:end])
    pred = lda.predict(x[end:])
    truth = y[end:]
    files[path.name] = {
        "train_rows": int(end),
        "test_rows": int(len(truth)),
        "accuracy": float((pred == truth).mean()),
        "confusion": confusion_matrix(truth, pred, labels=[0, 1, 2]).tolist(),
    }

out = {"sklearn": sklearn.__version__, "scenario": "self", "model": "lda", "files": files}
target = root / "tests" / "fixtures" / "evaluate_lda_2022.json"
target.write_text(json.dumps(out, indent=1) + "\n")
print(f"wrote {target} ({len(files)} recordings)")
