#!/usr/bin/env python3
"""Makes tests/fixtures/event_metrics.json: an independent reference of the event metrics that
`orthotact evaluate` reports (src/intent/events.rs), written from the definitions in issue 38
and ReactEMG's scoring, in plain Python (no numpy):

    python3 scripts/make_event_metrics_fixture.py

Each case is a file-set of label sequences with per-timestep predictions, some drawn near the
labels (a switch a few samples late, flickers, relax in between), some at random; the expected
values are computed here, not by orthotact.
"""
import json
import math
import pathlib
import random

RELAX = 0


def changes(truth):
    return [i for i in range(1, len(truth)) if truth[i] != truth[i - 1]]


def buffers(cs, n, rate, buffer_s):
    # Half-up rounding, as Rust's f64::round (Python's round() rounds half to even).
    half = max(0, math.floor(buffer_s * rate / 2 + 0.5))
    out, prev_end = [], 0
    for k, c in enumerate(cs):
        nxt = cs[k + 1] if k + 1 < len(cs) else n
        start = max(c - half, prev_end, 0)
        end = max(min(c + max(half, 1), nxt), start)
        out.append((start, end))
        prev_end = end
    return out


def judge(pred, truth, rate, buffer_s, relax_allowed):
    n = len(truth)
    cs = changes(truth)
    bs = buffers(cs, n, rate, buffer_s)
    result = []
    for k, c in enumerate(cs):
        a, b = truth[c - 1], truth[c]
        start, end = bs[k]
        hold_end = bs[k + 1][0] if k + 1 < len(bs) else n
        allowed = {a, b} | ({RELAX} if relax_allowed else set())
        buf = pred[start:end]
        ok_buffer = set(buf) <= allowed
        steps = [start + i for i in range(1, len(buf)) if buf[i - 1] == a and buf[i] == b]
        hold = pred[end:hold_end]
        if relax_allowed:
            ok_hold = len(hold) == 0 or (set(hold) <= {b, RELAX} and b in hold)
        else:
            ok_hold = all(p == b for p in hold)
        correct = ok_buffer and bool(steps) and ok_hold
        latency = min(abs(s - c) for s in steps) if correct else None
        result.append({"at": c, "correct": correct, "latency_samples": latency})
    return result


def median(v):
    if not v:
        return None
    v = sorted(v)
    m = len(v) // 2
    return v[m] if len(v) % 2 else (v[m - 1] + v[m]) / 2


def pooled(files, buffer_s, relax_allowed):
    raws, judged = [], []
    for f in files:
        truth, pred, rate = f["truth"], f["pred"], f["rate_hz"]
        raws.append(sum(p == t for p, t in zip(pred, truth)) / len(truth))
        judged += [(t, rate) for t in judge(pred, truth, rate, buffer_s, relax_allowed)]
    lat = [t["latency_samples"] * 1000.0 / rate for t, rate in judged if t["correct"]]
    return {
        "raw_accuracy": sum(raws) / len(raws),
        "transition_accuracy": (len(lat) / len(judged)) if judged else None,
        "transition_latency_ms": median(lat),
        "transitions": len(judged),
        "correct_transitions": len(lat),
        "per_file": [judge(f["pred"], f["truth"], f["rate_hz"], buffer_s, relax_allowed) for f in files],
    }


def segments(rng, n_segments):
    """Labels in blocks of 0.3-3 s at 10 Hz, relax between intents and direct changes too."""
    truth, label = [], 0
    for _ in range(n_segments):
        truth += [label] * rng.randint(3, 30)
        label = rng.choice([x for x in (0, 1, 2) if x != label])
    return truth


def predicted(rng, truth, style):
    if style == "random":
        return [rng.choice((0, 1, 2)) for _ in truth]
    lag = min(rng.randint(0, 8), len(truth))
    pred = [truth[0]] * lag + truth[: len(truth) - lag]
    for i in range(len(pred)):
        r = rng.random()
        if style == "flicker" and r < 0.05:
            pred[i] = rng.choice((0, 1, 2))
        elif style == "relax" and r < 0.08:
            pred[i] = RELAX
    return pred


def main():
    rng = random.Random(20261224)
    cases = []
    for n in range(60):
        files = []
        for _ in range(rng.randint(1, 3)):
            truth = segments(rng, rng.randint(1, 9))
            style = ["clean", "flicker", "relax", "random"][n % 4]
            files.append({"rate_hz": rng.choice([10.0, 12.5]), "truth": truth, "pred": predicted(rng, truth, style)})
        for buffer_s, relax_allowed in [(4.0, True), (1.0, False), (2.0, True)]:
            cases.append(
                {
                    "buffer_s": buffer_s,
                    "relax_allowed": relax_allowed,
                    "files": files,
                    "expected": pooled(files, buffer_s, relax_allowed),
                }
            )
    out = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "event_metrics.json"
    out.write_text(json.dumps({"generator": "scripts/make_event_metrics_fixture.py", "cases": cases}) + "\n")
    print(f"wrote {len(cases)} cases to {out}")


if __name__ == "__main__":
    main()
