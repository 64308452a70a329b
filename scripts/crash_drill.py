#!/usr/bin/env python3
"""SIGKILL drill: how many rows does a crash lose?

Runs `orthotact headless` on the wall clock (real time and 10x), kills it with SIGKILL at a random
moment of a recording, recovers the session with `orthotact sessions recover`, and compares the
rows kept with the rows the armband had produced by the moment of the kill (the open recording's
start, from its `recording-started` event, to the kill time, at the stream's rate × the speed).
The writer fsyncs at least once a second of wall time, so at most one second of rows may be lost:
100 rows at real time, 1000 at 10x (100 Hz stream).

    scripts/crash_drill.py [--runs 10] [--binary target/release/orthotact]

Prints one line per run and a summary per speed; exits 1 if any run lost more than the last second.
"""

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

RATE_HZ = 100  # the simulated armband's default stream


def run_once(binary: str, speed: float, rng: random.Random) -> dict:
    with tempfile.TemporaryDirectory() as root:
        data, cfg = os.path.join(root, "data"), os.path.join(root, "cfg")
        os.makedirs(cfg)
        args = [binary, "--data-dir", data, "--config-dir", cfg, "headless", "--protocol", "four-conditions",
                "--subject", "S1", "--speed", f"{speed:g}x", "--progress"]
        child = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        # A recording lasts 65 s of session time; kill somewhere in the first three of them, away
        # from the very start (recording 1 starts after the armband's first sample).
        wait = rng.uniform(2.0, 3 * 65.0 / speed if speed > 1 else 40.0)
        time.sleep(wait)
        killed_ns = time.time_ns()
        child.send_signal(signal.SIGKILL)
        child.wait()
        stderr = child.stderr.read()
        session = next(l.split(" ", 1)[1] for l in stderr.splitlines() if l.startswith("session "))
        events = [json.loads(l) for l in open(os.path.join(session, "events.jsonl"), "rb").read().splitlines()
                  if l.strip().endswith(b"}")]
        started = [e for e in events if e.get("event") == "recording-started"]
        ended = {(e["recording"], e["attempt"]) for e in events if e.get("event") == "recording-ended"}
        open_ones = [e for e in started if (e["recording"], e["attempt"]) not in ended]
        subprocess.run([binary, "--data-dir", data, "sessions", "recover", session], check=True,
                       stdout=subprocess.DEVNULL)
        meta = json.load(open(os.path.join(session, "session.json")))
        if not open_ones:
            return {"speed": speed, "wait_s": wait, "open": None, "lost": 0, "kept": 0, "produced": 0}
        rec = open_ones[-1]
        entry = next(r for r in meta["recordings"]
                     if r["outcome"] == "recovered" and rec["recording"] in r["file"])
        # Session time runs `speed` times the wall clock from the session's start (an event's
        # unix_ns is the start's unix time plus its session time).
        start_unix = events[0]["unix_ns"] - events[0]["t"] * 1e9
        killed_t = (killed_ns - start_unix) / 1e9 * speed
        produced = (killed_t - rec["t"]) * RATE_HZ
        kept = entry["samples"]
        # The last event before the kill was logged at most one tick (10 ms) before the sample.
        return {"speed": speed, "wait_s": wait, "open": rec["recording"], "kept": kept,
                "produced": round(produced), "lost": max(0, round(produced) - kept)}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--binary", default="target/release/orthotact")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    worst_ok = True
    for speed in (1.0, 10.0):
        limit = RATE_HZ * speed  # one second of wall time
        results = [run_once(a.binary, speed, rng) for _ in range(a.runs)]
        for r in results:
            print(f"{speed:>4g}x  killed after {r['wait_s']:6.1f} s in {r['open']}: produced {r['produced']:6d}, "
                  f"kept {r['kept']:6d}, lost {r['lost']:5d}")
        lost = sorted(r["lost"] for r in results)
        print(f"{speed:>4g}x  {len(lost)} kills: rows lost median {lost[len(lost) // 2]}, worst {lost[-1]} "
              f"(bound: the last second's flush, {limit:.0f} rows)\n")
        worst_ok &= lost[-1] <= limit
    return 0 if worst_ok else 1


if __name__ == "__main__":
    sys.exit(main())
