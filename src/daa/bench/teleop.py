"""`daa bench teleop`: what the operator feels, measured in a real browser on localhost.

A `daa teleop` process records (nothing is kept) while headless chromium, driven by
Playwright, holds motion keys at random moments; the page itself measures
- frame rate: frames drawn per second while recording (the station steps at 10 Hz);
- frame-to-screen: from the server taking the frame (after its step) to the page having
  drawn it (same machine, same wall clock);
- key-to-motion: from a key going down to the page drawing the first frame whose step
  applied it. It holds, on average, half a control period (50 ms at 10 Hz: the key waits
  for the next step), the step itself (physics and both eyes' render) and frame-to-screen.
There is no other library to time against; the reference is the station's own fixed
clock (a step every 100 ms of wall time, as a robot's control loop runs), timed in the same
run with the same key timings against the default, where a new motion starts the next step
as soon as the simulator is free. The step's own cost (`step`) is the floor of either.
"""

from __future__ import annotations

import argparse
import json
import random
import tempfile

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=20.0, help="recording time measured (default 20)")
    parser.add_argument("--task", default="grasp", help="task group (default grasp)")
    parser.add_argument("--height", type=int, default=180, help="image height (default 180)")
    parser.add_argument("--width", type=int, default=320, help="image width (default 320)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the key timings")


def _summary(values) -> dict:
    v = np.asarray(values, np.float64)
    if not v.size:
        return {"n": 0}
    return {"n": int(v.size), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "max": float(v.max())}


def measure(args: argparse.Namespace, fixed_clock: bool) -> dict:
    """One recording session in the browser; the page's measures, summarised."""
    from playwright.sync_api import sync_playwright

    from daa.teleop.browser import StationProcess, launch_chromium, open_station_page

    rng = random.Random(args.seed)  # the same key timings for either clock
    with tempfile.TemporaryDirectory(prefix="daa-bench-teleop-") as tmp, sync_playwright() as pw:
        station = StationProcess(f"{tmp}/data", "--tasks", args.task, "--height", str(args.height),
                                 "--width", str(args.width), "--horizon", "100000",
                                 *(["--fixed-clock"] if fixed_clock else []))
        browser = launch_chromium(pw)
        try:
            page = open_station_page(browser, station.url, (0.5, 0.5))
            page.keyboard.press("Enter")
            page.wait_for_function("document.getElementById('phase').textContent === 'recording'")
            elapsed, keys = 0.0, ["w", "s", "a", "d"]
            while elapsed < args.seconds * 1000:
                wait, hold = rng.uniform(120, 480), rng.uniform(150, 350)
                page.wait_for_timeout(wait)
                key = keys[rng.randrange(len(keys))]
                page.keyboard.down(key)
                page.wait_for_timeout(hold)
                page.keyboard.up(key)
                elapsed += wait + hold
            stats = page.evaluate("daaStats")
            page.keyboard.press("Escape")
            page.keyboard.press("Backspace")  # discard: the bench keeps nothing
        finally:
            browser.close()
            station.stop()
    frames = np.asarray(stats["frames"][1:], np.float64)  # the first waited for the start
    return {
        "task": args.task, "size": f"{args.width}x{args.height}",
        "clock": "fixed" if fixed_clock else "re-phased",
        "frames_per_s": float((len(frames) - 1) / ((frames[-1] - frames[0]) / 1000)) if len(frames) > 1 else 0.0,
        "frame_to_screen_ms": _summary(stats["frameToScreen"][1:]),
        "key_to_motion_ms": _summary(stats["keyToMotion"]),
        "step_ms": _summary(stats["stepMs"][1:]),
        "errors": stats["errors"],
    }


def run(args: argparse.Namespace) -> int:
    results = [measure(args, fixed_clock=True), measure(args, fixed_clock=False)]
    print(f"| {args.task}, {args.width}x{args.height} | clock | median ms | p95 ms | n |")
    print("|---|---|---|---|---|")
    for name in ("key_to_motion_ms", "frame_to_screen_ms", "step_ms"):
        for r in results:
            s = r[name]
            if s["n"]:
                print(f"| {name} | {r['clock']} | {s['median']:.1f} | {s['p95']:.1f} | {s['n']} |")
    for r in results:
        print(f"frames per second while recording ({r['clock']} clock): {r['frames_per_s']:.2f}")
    fixed, rephased = (r["key_to_motion_ms"].get("median", float("nan")) for r in results)
    print(f"key-to-motion, fixed clock / re-phased: {fixed / rephased:.2f}x")
    print(json.dumps(results))
    return 0
