"""Benchmark (not a test): what the operator console costs the realtime loop, and how live it is.

Each repetition runs, one after the other, the same realtime feedback run twice:

1. without the console (``hybrid-tunnel run feedback``: the launcher arms and starts);
2. with the console and its page open in headless Chromium (``run --console``; the page arms and
   starts the run, as an operator would),

and prints the loop's p50 and p99 latency from balance stamp to setpoint publish and the
platform's skipped ticks (the run summary's figures) side by side, with the page's update rate
(frames per second of wall time while running) and the delay from the balance sample's stamp to
the page's WebSocket receive (``Date.now()`` minus the sample's stamp, realtime stamps being wall
time; goal p50 <= 60 ms, p99 <= 150 ms) and from the supervisor's stamp of the end state to the
page (goal 250 ms).

Then ``--estops`` realtime runs (default 10) are each e-stopped from the page a second into the
run: the delay from the click (``Date.now()`` in the page just before it) to the supervisor's
stamp of ``estopped`` (goal p50 <= 100 ms). Medians over the repetitions; nothing is asserted.

    python benchmarks/bench_console.py --repeat 3 --duration 20 --estops 10
    python benchmarks/bench_console.py --rt-priority 0 --estops 0

Needs Debian's chromium and the test extra (playwright). The machine is shared and noisy: quote
medians, side by side.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
sys.path.insert(0, str(REPO))
from tests.ros_harness import start_cli  # noqa: E402  (the tests' CLI process, LOCALHOST)


def _figures(bag: Path) -> dict[str, Any]:
    # --out holds one directory per run; OUT/latest is the newest
    summary = json.loads((bag / "latest" / "summary.json").read_text())
    latency = summary.get("latency_balance_stamp_to_setpoint_publish") or {}
    return {
        "state": summary.get("final_state"),
        "p50_us": latency.get("p50_us"),
        "p99_us": latency.get("p99_us"),
        "caught_up_ticks": (summary.get("platform_timing") or {}).get("caught_up_ticks"),
    }


def _run_args(out: Path, duration_s: float, rt_priority: int) -> list[str]:
    """The realtime feedback run both sides of the comparison make (``out`` holds its run)."""
    return [
        "run",
        "feedback",
        "--duration",
        str(duration_s),
        "--out",
        str(out),
        "--rt-priority",
        str(rt_priority),
    ]


def bare(out: Path, duration_s: float, rt_priority: int) -> dict[str, Any]:
    process = start_cli(_run_args(out, duration_s, rt_priority))
    process.communicate(timeout=duration_s + 300)
    return _figures(out)


def with_console(out: Path, duration_s: float, rt_priority: int, chromium: str) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    process = start_cli(
        [
            *_run_args(out, duration_s, rt_priority),
            "--console",
            "--console-port",
            "0",
            "--console-linger",
            "0",
        ]
    )
    assert process.stdout is not None
    url = None
    for line in process.stdout:
        match = re.search(r"console: (http://\S+)", line)
        if match:
            url = match.group(1)
            break
    if url is None:
        raise SystemExit("the console did not start")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        page = _started_page(browser, url)
        page.wait_for_function(
            "window.consoleStats.ends.length > 0", timeout=(duration_s + 120) * 1000
        )
        latencies = page.evaluate("window.consoleStats.latenciesS")
        times_ms = page.evaluate("window.consoleStats.sampleTimesMs")
        end = page.evaluate("window.consoleStats.ends[0]")
        redraws = page.evaluate("window.consoleStats.redrawMs")
        to_console = page.evaluate("window.consoleStats.toConsoleS")
        browser.close()
    process.communicate(timeout=300)
    figures = _figures(out)
    figures["redraw_p50_ms"] = statistics.median(redraws) if redraws else None
    figures["stamp_to_console_send_p50_ms"] = (
        1000 * statistics.median(to_console) if to_console else None
    )
    span_s = (times_ms[-1] - times_ms[0]) / 1000 if len(times_ms) > 1 else float("nan")
    figures["page_rate_hz"] = (len(times_ms) - 1) / span_s if span_s > 0 else None
    figures["page_delay_p50_ms"] = 1000 * statistics.median(latencies) if latencies else None
    figures["page_delay_p99_ms"] = (
        1000 * sorted(latencies)[int(0.99 * (len(latencies) - 1))] if latencies else None
    )
    figures["end_state_to_page_ms"] = 1000 * (end["page_s"] - end["stamp_s"])
    return figures


def _started_page(browser: Any, url: str) -> Any:
    """A page on ``url`` that armed and started the run (pressing until the supervisor accepts)."""
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.on("dialog", lambda dialog: dialog.accept())
    page.goto(url)
    page.wait_for_function("window.consoleStats.frames > 0", timeout=60000)
    for button in ("arm", "start"):
        deadline = time.monotonic() + 90
        while True:
            count = page.evaluate("window.consoleStats.replies.length")
            page.click(f"#{button}")
            page.wait_for_function(f"window.consoleStats.replies.length > {count}", timeout=30000)
            if page.evaluate("window.consoleStats.replies.at(-1).ok"):
                break
            if time.monotonic() > deadline:
                raise SystemExit(f"{button} refused")
            page.wait_for_timeout(250)
    return page


def estop_delay(out: Path, rt_priority: int, chromium: str) -> dict[str, Any]:
    """One realtime run e-stopped from the page after a second: click to the supervisor's
    stamp of ``estopped``, and that stamp to the page."""
    from playwright.sync_api import sync_playwright

    process = start_cli(
        [
            *_run_args(out, 30.0, rt_priority),
            "--console",
            "--console-port",
            "0",
            "--console-linger",
            "0",
        ]
    )
    assert process.stdout is not None
    url = None
    for line in process.stdout:
        match = re.search(r"console: (http://\S+)", line)
        if match:
            url = match.group(1)
            break
    if url is None:
        raise SystemExit("the console did not start")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        page = _started_page(browser, url)
        page.wait_for_function(
            "live.t.length > 0 && live.t[live.t.length - 1] > 1.0", timeout=60000
        )
        clicked_s = page.evaluate(
            "() => { const t = Date.now() / 1000; "
            "document.querySelector('#estop').click(); return t; }"
        )
        page.wait_for_function("window.consoleStats.ends.length > 0", timeout=60000)
        end = page.evaluate("window.consoleStats.ends[0]")
        browser.close()
    process.communicate(timeout=300)
    return {
        "state": end["state"],
        "click_to_supervisor_ms": 1000 * (end["stamp_s"] - clicked_s),
        "supervisor_to_page_ms": 1000 * (end["page_s"] - end["stamp_s"]),
    }


def _median(values: list[Any]) -> Any:
    numbers = [v for v in values if isinstance(v, int | float)]
    return statistics.median(numbers) if numbers else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--rt-priority", type=int, default=50)
    parser.add_argument("--estops", type=int, default=10, help="e-stopped runs (0: none)")
    args = parser.parse_args()
    chromium = shutil.which("chromium")
    if chromium is None:
        raise SystemExit("needs Debian's chromium: apt-get install chromium")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for index in range(args.repeat):
            base = bare(Path(tmp) / f"bare{index}", args.duration, args.rt_priority)
            live = with_console(
                Path(tmp) / f"console{index}", args.duration, args.rt_priority, chromium
            )
            rows.append((base, live))
            print(f"[{index}] without console: {base}", flush=True)
            print(f"[{index}] with console:    {live}", flush=True)
    print("medians over", args.repeat, "repetitions (without | with console):")
    for key in ("p50_us", "p99_us", "caught_up_ticks"):
        print(
            f"  {key}: {_median([b[key] for b, _ in rows])} | {_median([c[key] for _, c in rows])}"
        )
    for key in (
        "page_rate_hz",
        "page_delay_p50_ms",
        "page_delay_p99_ms",
        "end_state_to_page_ms",
        "redraw_p50_ms",
        "stamp_to_console_send_p50_ms",
    ):
        print(f"  {key}: {_median([c[key] for _, c in rows])}")
    stops = []
    with tempfile.TemporaryDirectory() as tmp:
        for index in range(args.estops):
            stops.append(estop_delay(Path(tmp) / f"estop{index}", args.rt_priority, chromium))
            print(f"[estop {index}] {stops[-1]}", flush=True)
    if stops:
        print(f"e-stop from the page, medians of {len(stops)}:")
        for key in ("click_to_supervisor_ms", "supervisor_to_page_ms"):
            print(f"  {key}: {_median([s[key] for s in stops])}")


if __name__ == "__main__":
    main()
