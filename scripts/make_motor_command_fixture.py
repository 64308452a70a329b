#!/usr/bin/env python3
"""Makes tests/fixtures/motor_command.json: an independent reference of the accuracies the
thesis's EMG chapters score the orthosis by (src/intent/metrics.rs), in plain Python:

    python3 scripts/make_motor_command_fixture.py

Written from the definitions, not from orthotact's code:

- decisions: the live pipeline decides every floor(rate / decision_hz) samples (at least every
  sample), the first at the end of the first full decision period;
- decision accuracy: the decided intent against the cue, at each decision;
- motor-command accuracy: the pose the decisions leave the orthosis in (open or close moves it
  there, relax leaves it where it is) against the pose the cues ask for (a relax cue keeps the
  pose the last open or close cue asked for); before the first open or close both are at rest.

Each case is a label stream (cued blocks of relax, open and close, as the protocols cue them)
with predictions drawn near the labels (late switches, flickers to relax, wrong intents) or at
random, at the rates the lab records at, each stream a string of digits (0 relax, 1 open,
2 close). Expected values are computed here.
"""
import json
import pathlib
import random

RELAX = 0


def decisions(n, rate, decision_hz):
    step = max(1, int(rate // decision_hz))
    return range(step - 1, n, step)


def decision_accuracy(pred, truth, rate, decision_hz):
    idx = list(decisions(len(truth), rate, decision_hz))
    if not idx:
        return 0.0
    return sum(pred[i] == truth[i] for i in idx) / len(idx)


def motor_command_accuracy(pred, truth, rate, decision_hz):
    idx = list(decisions(len(truth), rate, decision_hz))
    if not idx:
        return 0.0
    hits = 0
    for i in idx:
        # The pose after every decision up to this one: the last non-relax decision.
        made = [pred[j] for j in idx if j <= i and pred[j] != RELAX]
        asked = [truth[j] for j in range(i + 1) if truth[j] != RELAX]
        pose = made[-1] if made else None
        wanted = asked[-1] if asked else None
        hits += pose == wanted
    return hits / len(idx)


def cued_stream(rng, rate, blocks):
    truth = []
    for _ in range(blocks):
        intent = rng.choice([1, 2])
        truth += [RELAX] * int(rate * rng.uniform(0.5, 2.0))
        truth += [intent] * int(rate * rng.uniform(0.5, 2.0))
    return truth


def near(rng, truth, rate, lag_s, flicker, wrong):
    lag = int(lag_s * rate)
    pred = [RELAX] * lag + truth[: len(truth) - lag]
    out = []
    for p in pred:
        r = rng.random()
        if r < flicker:
            out.append(RELAX)
        elif r < flicker + wrong:
            out.append(3 - p if p != RELAX else rng.choice([1, 2]))
        else:
            out.append(p)
    return out


def main():
    rng = random.Random(38)
    cases = []
    for rate in [50.0, 100.0, 2000.0 / 3.0]:
        for kind in ["near", "late", "noisy", "random"]:
            truth = cued_stream(rng, rate, blocks=3)
            if kind == "near":
                pred = near(rng, truth, rate, 0.0, 0.02, 0.01)
            elif kind == "late":
                pred = near(rng, truth, rate, 0.4, 0.0, 0.0)
            elif kind == "noisy":
                pred = near(rng, truth, rate, 0.2, 0.2, 0.1)
            else:
                pred = [rng.choice([0, 1, 2]) for _ in truth]
            cases.append({"name": f"{kind} at {rate:g} Hz", "rate": rate, "decision_hz": 5.0, "pred": pred, "truth": truth})
    # Every sample a decision (the thesis's SemiEMG scoring), and a rate below the decisions'.
    truth = cued_stream(rng, 20.0, blocks=5)
    cases.append({"name": "every sample", "rate": 20.0, "decision_hz": 20.0, "pred": near(rng, truth, 20.0, 0.3, 0.1, 0.05), "truth": truth})
    cases.append({"name": "rate below the decisions'", "rate": 3.0, "decision_hz": 5.0, "pred": [0, 1, 0, 0, 2, 2, 0], "truth": [0, 1, 1, 0, 2, 0, 0]})
    # A relax cue keeps the hand where the last cue put it; an early open is a miss until cued.
    cases.append({"name": "relax keeps the pose", "rate": 5.0, "decision_hz": 5.0, "pred": [1, 0, 0, 2, 0, 0], "truth": [0, 1, 0, 0, 2, 0]})
    cases.append({"name": "never moved", "rate": 10.0, "decision_hz": 5.0, "pred": [0] * 30, "truth": [0] * 10 + [1] * 10 + [0] * 10})
    cases.append({"name": "empty", "rate": 100.0, "decision_hz": 5.0, "pred": [], "truth": []})
    for c in cases:
        c["decision_accuracy"] = decision_accuracy(c["pred"], c["truth"], c["rate"], c["decision_hz"])
        c["motor_command_accuracy"] = motor_command_accuracy(c["pred"], c["truth"], c["rate"], c["decision_hz"])
    for c in cases:
        # One digit a sample keeps the file small.
        c["pred"] = "".join(map(str, c["pred"]))
        c["truth"] = "".join(map(str, c["truth"]))
    out = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "motor_command.json"
    out.write_text(json.dumps({"generator": "scripts/make_motor_command_fixture.py", "cases": cases}) + "\n")
    print(f"{out}: {len(cases)} cases")


if __name__ == "__main__":
    main()
