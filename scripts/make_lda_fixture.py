#!/usr/bin/env python3
"""Makes tests/fixtures/lda_sklearn.json: scikit-learn's LinearDiscriminantAnalysis(solver="lsqr")
on a small 3-class, 8-feature problem, for shrinkage None, 0.3 and "auto". orthotact's LDA must
match it to 1e-6. Needs numpy and scikit-learn (any recent version):

    python3 -m venv /tmp/skl && /tmp/skl/bin/pip install numpy scikit-learn
    /tmp/skl/bin/python scripts/make_lda_fixture.py
"""
import json
import pathlib

import numpy as np
import sklearn
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

rng = np.random.default_rng(20261213)
# Unequal class sizes so the priors matter; correlated features so the covariance matters.
sizes = [40, 30, 20]
mixing = rng.normal(size=(8, 8)) * 0.3 + np.eye(8)
means = rng.normal(scale=1.0, size=(3, 8))
X = np.vstack([rng.normal(size=(n, 8)) @ mixing + means[k] for k, n in enumerate(sizes)])
y = np.concatenate([[k] * n for k, n in enumerate(sizes)])
X_test = rng.normal(size=(25, 8)) @ mixing + means[rng.integers(0, 3, size=25)]

cases = []
for shrinkage in [None, 0.3, "auto"]:
    lda = LinearDiscriminantAnalysis(solver="lsqr", shrinkage=shrinkage).fit(X, y)
    cases.append(
        {
            "shrinkage": shrinkage,
            "coef": lda.coef_.tolist(),
            "intercept": lda.intercept_.tolist(),
            "means": lda.means_.tolist(),
            "priors": lda.priors_.tolist(),
            "proba": lda.predict_proba(X_test).tolist(),
            "predict": lda.predict(X_test).tolist(),
        }
    )

out = {
    "generated_by": f"scripts/make_lda_fixture.py with scikit-learn {sklearn.__version__}, numpy {np.__version__}",
    "X": X.tolist(),
    "y": y.tolist(),
    "X_test": X_test.tolist(),
    "cases": cases,
}
path = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "lda_sklearn.json"
path.write_text(json.dumps(out, indent=1) + "\n")
print(f"wrote {path}")
