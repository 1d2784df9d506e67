"""The operator console in a real headless Chromium during lockstep and realtime runs.

The launcher runs with ``--console``: it waits for the operator, who arms and starts the run from
the page (both confirmed), watches the live curves fill, and in the second test presses E-STOP;
the bag tells whether the platform braked within the setpoint publisher's stopping time. Bad
WebSocket input during the run is refused and changes nothing. In realtime (wall-clock stamps)
the curves are counted on the run's own time axis (0 to ``--duration``); a run faulted on purpose
(a fault injection in its config), one whose model node is killed and one e-stopped from the page
each show their end state with the supervisor's reason (the one ``summary.json`` records); a
supervisor stopped with SIGSTOP turns the page stale. The delay from the supervisor's stamp to
the page is printed, not asserted (speed: benchmarks/bench_console.py). Chromium is Debian's
package: in CI (root, ``CI`` set) the fixture installs it when it is missing; elsewhere a missing
browser is a skip that says how to install it.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from msgs_py import convert, topics
from msgs_py.bag.reader import is_finished, read_bag
from ros_nodes import names
from tests.ros_harness import latest_run, start_cli

pytestmark = pytest.mark.ros

STOPPING_TIME_S = 0.15
"""The setpoint publisher's default stopping time (docs/safety.md): the e-stop's bound."""
SCREENSHOT_ENV = "HYBRID_TUNNEL_CONSOLE_SCREENSHOT"
"""If set, the path where the clean realtime run's screenshot is written (docs/console.png)."""
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
REPO = Path(__file__).resolve().parent.parent
CURVES = ("target_heave_m", "setpoint_heave_m", "measured_heave_m", "moment_x_nm")


@pytest.fixture(scope="module")
def chromium() -> str:
    path = shutil.which("chromium") or (
        "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None
    )
    if path is None and os.environ.get("CI") and os.geteuid() == 0:
        subprocess.run(
            "apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium",
            shell=True,
            check=True,
            timeout=900,
            capture_output=True,
        )
        path = shutil.which("chromium")
    if path is None:
        pytest.skip("Debian's chromium is not installed: apt-get install chromium")
    pytest.importorskip("playwright.sync_api", reason="pip install playwright (test extra)")
    return path


_STARTED: list[subprocess.Popen[str]] = []


@pytest.fixture(autouse=True)
def _no_launcher_left() -> Any:
    """A test that fails mid-run leaves no launcher behind: SIGINT (it stops its nodes), then
    SIGKILL after a bounded wait."""
    yield
    while _STARTED:
        process = _STARTED.pop()
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=10)


class ConsoleRun:
    """A ``run --console`` launcher process, its printed lines and its console's address."""

    def __init__(
        self,
        tmp_path: Path,
        duration_s: float,
        clock: str = "lockstep",
        config: Path | None = None,
        linger_s: float = 0.0,
        *,
        sigint_ignored: bool = False,
    ) -> None:
        self.out = tmp_path / "runs"
        self.duration_s = duration_s
        extra = ["--config", str(config)] if config is not None else []
        self.process = start_cli(
            [
                "run",
                "feedback",
                "--clock",
                clock,
                "--duration",
                str(duration_s),
                "--out",
                str(self.out),
                *extra,
                "--console",
                "--console-port",
                "0",
                "--console-linger",
                str(linger_s),
            ],
            sigint_ignored=sigint_ignored,
        )
        _STARTED.append(self.process)
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.url = self.wait_line(r"console: (http://\S+)", 120.0).group(1)

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.output.append(line)
            self.lines.put(line)

    def wait_line(self, pattern: str, timeout_s: float) -> re.Match[str]:
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"no line matching {pattern!r}:\n{''.join(self.output)}")
            try:
                line = self.lines.get(timeout=remaining)
            except queue.Empty:
                continue
            match = re.search(pattern, line)
            if match:
                return match

    def finish(self, timeout_s: float = 120.0) -> int:
        try:
            return self.process.wait(timeout=timeout_s)
        finally:
            if self.process.poll() is None:
                self.process.kill()

    def node_pid(self, node: str) -> int:
        """The pid of the launcher's child running ``node`` (from /proc: its module)."""
        module = names.MODULES[node]
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                stat = (entry / "stat").read_text()
                cmdline = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            parent = int(stat.rsplit(")", 1)[1].split()[1])
            if parent == self.process.pid and module.encode() in cmdline:
                return int(entry.name)
        raise AssertionError(f"no child process of the launcher runs {module}")

    @property
    def bag(self) -> Path:
        """The run's directory (``--out`` holds one per run, ``latest`` the newest)."""
        return latest_run(self.out)


def _launch(playwright: Any, chromium: str) -> Any:
    return playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)


@contextlib.contextmanager
def _console_page(chromium: str, url: str) -> Iterator[Any]:
    """The console's page at ``url`` in a headless Chromium, closed on leaving."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = _launch(playwright, chromium)
        try:
            yield _open_page(browser, url)
        finally:
            browser.close()


def _open_page(browser: Any, url: str) -> Any:
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.on("dialog", lambda dialog: dialog.accept())  # arm and start ask for a confirmation
    page.goto(url)
    page.wait_for_function("window.consoleStats && window.consoleStats.frames > 0", timeout=60000)
    return page


def _press(page: Any, button: str, timeout_s: float = 90.0) -> dict[str, Any]:
    """Press ``button`` until the supervisor accepts it (arming waits for configured nodes)."""
    deadline = time.monotonic() + timeout_s
    while True:
        count = page.evaluate("window.consoleStats.replies.length")
        page.click(f"#{button}")
        page.wait_for_function(f"window.consoleStats.replies.length > {count}", timeout=30000)
        reply = page.evaluate("window.consoleStats.replies[window.consoleStats.replies.length-1]")
        if reply["ok"] or time.monotonic() > deadline:
            return reply
        page.wait_for_timeout(250)  # the supervisor refused (nodes still configuring): again


def _setpoints(bag: Path) -> np.ndarray:
    rows = []
    for record in read_bag(bag):
        if record.topic == topics.PLATFORM_SETPOINT:
            point = record.message.points[0]
            rows.append(
                [convert.header_stamp_ns(record.message), *point.velocities, *point.positions]
            )
    return np.array(rows)


def _states_seen(page: Any) -> list[str]:
    return list(page.evaluate("window.consoleStats.states"))


def _wait_ended(page: Any, run: ConsoleRun, timeout_s: float) -> None:
    _wait_page(
        page,
        run,
        "['done', 'fault', 'estopped'].some(s => window.consoleStats.states.includes(s))",
        timeout_s,
        "the end of the run",
    )


def _wait_page(page: Any, run: ConsoleRun, condition: str, timeout_s: float, what: str) -> None:
    """Wait until ``condition`` holds on the page; else fail with what the page and the launcher
    saw (a bare Playwright timeout says neither)."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    try:
        page.wait_for_function(condition, timeout=timeout_s * 1000.0)
    except PlaywrightTimeout:
        stats = page.evaluate(
            "({states: window.consoleStats.states, samples: window.consoleStats.samples,"
            " frames: window.consoleStats.frames, errors: window.consoleStats.errors,"
            " ends: window.consoleStats.ends, stale: window.consoleStats.stale.slice(-3)})"
        )
        raise AssertionError(
            f"the page saw no {what} in {timeout_s:.0f} s: {stats}\n"
            f"launcher output:\n{''.join(run.output)}"
        ) from None


@pytest.mark.timeout(400)
def test_a_run_armed_and_started_from_the_page_ends_done_with_live_curves(chromium, tmp_path):
    run = ConsoleRun(tmp_path, duration_s=2.0)
    with _console_page(chromium, run.url) as page:
        assert page.locator("#estop").is_visible() and page.locator("#estop").is_enabled()
        assert _press(page, "arm")["ok"]
        assert _press(page, "start")["ok"]
        page.wait_for_function("window.consoleStats.samples > 10", timeout=120000)
        errors_before = page.evaluate("window.consoleStats.errors.length")
        page.evaluate("socket.send('{not json')")  # bad input mid-run: refused, run unharmed
        page.evaluate("socket.send(JSON.stringify({type: 'command', command: 'launch'}))")
        page.wait_for_function(
            f"window.consoleStats.errors.length >= {errors_before + 2}", timeout=30000
        )
        _wait_ended(page, run, 240.0)
        if os.environ.get(SCREENSHOT_ENV):
            page.screenshot(path=os.environ[SCREENSHOT_ENV])
        states = _states_seen(page)
        live = page.evaluate("live.series.measured_heave_m.filter(v => v !== null).length")
    code = run.finish()
    assert code == 0, "".join(run.output)
    # every transition of the supervisor's state machine reaches the page, none is sampled away
    assert states == ["idle", "armed", "running", "stopping", "done"], states
    assert live > 10, f"only {live} live heave samples reached the page"
    assert is_finished(run.bag)
    setpoints = _setpoints(run.bag)
    assert len(setpoints) >= 2000, f"{len(setpoints)} setpoints recorded of a 2 s run at 1 kHz"
    summary = json.loads((run.bag / "summary.json").read_text())
    assert summary["final_state"] == "done", summary["final_state"]


@pytest.mark.timeout(400)
def test_e_stop_from_the_page_brakes_within_the_stopping_time(chromium, tmp_path):
    run = ConsoleRun(tmp_path, duration_s=30.0)
    with _console_page(chromium, run.url) as page:
        assert _press(page, "arm")["ok"]
        assert _press(page, "start")["ok"]
        # in the gust (0.2-0.3 s of run time), when the platform moves
        page.wait_for_function(
            "window.consoleStats.samples > 0 && live.t[live.t.length - 1] > 0.25",
            timeout=120000,
        )
        replies_before = page.evaluate("window.consoleStats.replies.length")
        page.click("#estop")  # no confirmation
        page.wait_for_function(
            f"window.consoleStats.replies.length > {replies_before}", timeout=30000
        )
        reply = page.evaluate("window.consoleStats.replies[window.consoleStats.replies.length-1]")
        _wait_ended(page, run, 120.0)
    run.finish()
    assert reply["command"] == "estop" and reply["ok"], reply
    brake_ns = next(
        r.stamp_ns
        for r in read_bag(run.bag)
        if r.topic == topics.SETPOINT_COMMAND and r.message.data == "brake"
    )
    setpoints = _setpoints(run.bag)
    before = setpoints[(setpoints[:, 0] < brake_ns) & (setpoints[:, 0] > brake_ns - 0.02e9)]
    assert np.max(np.abs(before[:, 1:3])) > 0.0, "the platform was not moving at the e-stop"
    moving = setpoints[np.any(setpoints[:, 1:3] != 0.0, axis=1)]
    stop_s = (moving[:, 0].max() - brake_ns) * 1e-9
    assert stop_s <= STOPPING_TIME_S, f"still moving {stop_s:.4f} s after the e-stop"


# --- realtime ------------------------------------------------------------------------------

_POINTS_ON_AXIS = """(name) => {
  const chart = {target_heave_m: [charts.heave, 1], setpoint_heave_m: [charts.heave, 2],
    measured_heave_m: [charts.heave, 3], moment_x_nm: [charts.loads, 1]}[name];
  const [plot, k] = chart;
  const xs = plot.data[0], ys = plot.data[k];
  let n = 0;
  for (let i = 0; i < xs.length; i++) {
    if (ys[i] !== null && ys[i] !== undefined && xs[i] >= 0 && xs[i] <= durationS) n++;
  }
  return n;
}"""


def _end_on_page(page: Any, state: str) -> dict[str, Any]:
    """The page's first report of ``state`` with its reason and the supervisor's stamp."""
    ends = page.evaluate("window.consoleStats.ends")
    found = [end for end in ends if end["state"] == state]
    assert found, f"the page showed no {state} with a reason: {ends}"
    end = found[0]
    print(
        f"{state} on the page {1000 * (end['page_s'] - end['stamp_s']):.0f} ms after the "
        f"supervisor's stamp: {end['reason']}"
    )
    return end


def _summary(run: ConsoleRun) -> dict[str, Any]:
    return json.loads((run.bag / "summary.json").read_text())


@pytest.mark.timeout(400)
def test_a_realtime_run_draws_live_curves_on_its_own_time_axis(chromium, tmp_path):
    duration_s = 3.0
    # started as `cmd &` would be (SIGINT ignored from birth): the linger still ends on SIGINT
    run = ConsoleRun(
        tmp_path, duration_s=duration_s, clock="realtime", linger_s=120.0, sigint_ignored=True
    )
    with _console_page(chromium, run.url) as page:
        assert page.evaluate("durationS") == duration_s  # the axis follows --duration
        assert page.locator("#start").is_disabled()  # not armed yet
        assert _press(page, "arm")["ok"]
        assert _press(page, "start")["ok"]
        if os.environ.get(SCREENSHOT_ENV):  # mid-run: the reference drawn ahead of the live
            page.wait_for_function(
                f"live.t.length && live.t[live.t.length - 1] > {0.7 * duration_s}",
                timeout=120000,
            )
            page.screenshot(path=os.environ[SCREENSHOT_ENV])
        _wait_ended(page, run, 240.0)
        page.wait_for_timeout(300)  # the last animation frame
        points = {name: page.evaluate(_POINTS_ON_AXIS, name) for name in CURVES}
        stamps = page.evaluate("[live.t[0], live.t[live.t.length - 1]]")
        # a sample is sent once, when a new one arrived: no stamp twice
        repeated = page.evaluate("live.stamps.length - new Set(live.stamps).size")
        received = page.evaluate("window.consoleStats.samples")
        reference_end = page.evaluate("reference.t_s[reference.t_s.length - 1]")
        x_range = page.evaluate("[charts.heave.scales.x.min, charts.heave.scales.x.max]")
        readout = page.locator("#ro-heave").inner_text()
        states = _states_seen(page)
        width = page.evaluate("document.documentElement.scrollWidth")
        # the post-run view in one click: the run's link, once its summary is written
        run.wait_line(r"console still at", 120.0)
        _wait_page(
            page,
            run,
            "[...document.querySelectorAll('#runs li')]"
            ".some(li => li.textContent.includes('done'))",
            60.0,
            "the run listed done",
        )
        page.locator("#runs li", has_text="done").locator("a").first.click()
        page.wait_for_selector("#run-detail pre", timeout=30000)
        detail = page.locator("#run-detail pre").inner_text()
    run.process.send_signal(signal.SIGINT)  # the console lingers until Ctrl-C
    assert run.finish(timeout_s=30.0) == 0, "".join(run.output)  # not the 120 s linger
    assert json.loads(detail)["final_state"] == "done"
    assert width <= 1400, f"the page is {width} px wide in a 1400 px window"
    assert states[-1] == "done", states
    # 20 Hz for 3 s: 60 samples; a loaded machine may thin them, never to a handful
    for name, count in points.items():
        assert count >= 20, f"{name}: {count} points on the run's axis 0-{duration_s} s: {points}"
    assert repeated == 0, f"{repeated} of {received} samples re-sent with a stamp seen before"
    first, last = stamps
    assert 0.0 <= first < 0.5 and duration_s - 1.0 < last < duration_s + 1.0, stamps
    assert x_range == [0, duration_s], x_range
    assert reference_end > duration_s - 0.01, "the reference is not drawn to the run's end"
    assert readout != "--"
    assert _summary(run)["final_state"] == "done"


def _faulting_config(tmp_path: Path) -> Path:
    """The default run with its heave target replaced beyond the stroke at 0.5 s (a guard trip:
    docs/safety.md)."""
    config = yaml.safe_load((REPO / "sim_core" / "data" / "default_run.yaml").read_text())
    config["faults"] = {"target_heave_at_s": 0.5, "target_heave_m": 1.0}
    path = tmp_path / "fault.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


@pytest.mark.timeout(400)
def test_a_realtime_run_faulted_on_purpose_shows_fault_and_its_reason(chromium, tmp_path):
    run = ConsoleRun(tmp_path, 5.0, clock="realtime", config=_faulting_config(tmp_path))
    with _console_page(chromium, run.url) as page:
        assert _press(page, "arm")["ok"]
        assert _press(page, "start")["ok"]
        _wait_page(page, run, "window.consoleStats.ends.length > 0", 120.0, "end with a reason")
        end = _end_on_page(page, "fault")
        badge = page.locator("#state").inner_text()
        shown_reason = page.locator("#reason").inner_text()
        guard_lamp = page.locator("#lamp-guard").get_attribute("class")
    run.finish()
    summary = _summary(run)
    assert summary["final_state"] == "fault", summary["final_state"]
    assert end["reason"] == summary["reason"], (end, summary["reason"])
    assert badge == "fault" and shown_reason == summary["reason"]
    assert "alarm" in guard_lamp, f"a guard trip ({summary['reason']}) with the lamp {guard_lamp}"


@pytest.mark.timeout(400)
def test_a_realtime_run_whose_model_node_dies_shows_fault_naming_it(chromium, tmp_path):
    run = ConsoleRun(tmp_path, 30.0, clock="realtime")
    with _console_page(chromium, run.url) as page:
        assert _press(page, "arm")["ok"]
        assert _press(page, "start")["ok"]
        _wait_page(
            page,
            run,
            "lastState === 'running' && live.t.length > 5 && live.t[live.t.length - 1] > 0.3",
            120.0,
            "live samples while running",
        )
        model = run.node_pid(names.MODEL)
        os.kill(model, signal.SIGKILL)
        _wait_page(page, run, "window.consoleStats.ends.length > 0", 120.0, "end with a reason")
        end = _end_on_page(page, "fault")
        # the dead node falls silent: its row and the stale lamp turn red
        _wait_page(
            page,
            run,
            f"window.consoleStats.stale.some(s => s.stale.includes('{names.MODEL}'))",
            60.0,
            "stale model node",
        )
        stale_text = page.locator("#stale-text").inner_text()
    run.finish()
    summary = _summary(run)
    assert summary["final_state"] == "fault"
    # the launcher appends the exit it saw to the supervisor's reason, which the page shows
    assert summary["reason"].startswith(end["reason"]), (end, summary["reason"])
    assert names.MODEL in stale_text, stale_text
    # the watchdog that saw it first names the silent target or the stale wrench (test_faults)
    assert "target stale" in end["reason"] or "wrench stale" in end["reason"], end


@pytest.mark.timeout(400)
def test_e_stop_from_the_page_in_realtime_shows_estopped_and_its_reason(chromium, tmp_path):
    run = ConsoleRun(tmp_path, 30.0, clock="realtime")
    with _console_page(chromium, run.url) as page:
        assert _press(page, "arm")["ok"]
        assert _press(page, "start")["ok"]
        page.wait_for_function("window.consoleStats.samples > 5", timeout=120000)
        page.click("#estop")  # no confirmation
        _wait_page(page, run, "window.consoleStats.ends.length > 0", 120.0, "end with a reason")
        end = _end_on_page(page, "estopped")
        beside = page.locator("#estop-alarm").inner_text()
    run.finish()
    summary = _summary(run)
    assert summary["final_state"] == "estopped"
    assert end["reason"] == summary["reason"] and "estop" in end["reason"], (end, summary)
    assert beside == "ok"


@pytest.mark.timeout(400)
def test_a_silent_supervisor_turns_the_page_stale_until_it_is_heard_again(chromium, tmp_path):
    run = ConsoleRun(tmp_path, 2.0, clock="lockstep")
    with _console_page(chromium, run.url) as page:
        _wait_page(
            page,
            run,
            "document.querySelector('#lamp-supervisor').className.includes('ok')",
            120.0,
            "supervisor lamp green",
        )
        supervisor = run.node_pid(names.SUPERVISOR)
        before = page.evaluate("window.consoleStats.stale.length")
        os.kill(supervisor, signal.SIGSTOP)
        try:
            _wait_page(
                page,
                run,
                f"window.consoleStats.stale.slice({before})"
                ".some(s => s.stale.includes('supervisor'))",
                60.0,
                "stale supervisor",
            )
            badge = page.locator("#state").inner_text()
            lamp = page.locator("#lamp-supervisor").get_attribute("class")
            stale_lamp = page.locator("#lamp-stale").get_attribute("class")
            reason = page.locator("#reason").inner_text()
        finally:
            os.kill(supervisor, signal.SIGCONT)
        _wait_page(
            page,
            run,
            "document.querySelector('#lamp-supervisor').className.includes('ok')",
            60.0,
            "supervisor heard again",
        )
        badge_after = page.locator("#state").inner_text()
        page.click("#estop")  # end the run from the page
        _wait_ended(page, run, 120.0)
    run.finish()
    assert badge == "lost", badge
    assert "alarm" in lamp and "alarm" in stale_lamp, (lamp, stale_lamp)
    assert "supervisor not heard" in reason, reason
    assert badge_after == "idle", badge_after


@pytest.mark.timeout(400)
def test_a_button_pressed_while_disconnected_says_so(chromium, tmp_path):
    """The console process is killed under the page: the page says disconnected, and E-STOP
    (always enabled) says it was not sent; the run goes on and is stopped from the command line."""
    run = ConsoleRun(tmp_path, 2.0, clock="lockstep")
    with _console_page(chromium, run.url) as page:
        os.kill(run.node_pid(names.CONSOLE), signal.SIGKILL)
        _wait_page(
            page,
            run,
            "document.querySelector('#state').textContent === 'disconnected'",
            60.0,
            "disconnection",
        )
        page.click("#estop")
        beside = page.locator("#estop-alarm").inner_text()
        not_sent = page.evaluate("window.consoleStats.notSent")
    run.process.send_signal(signal.SIGINT)
    run.finish()
    assert not_sent == ["estop"]
    assert "not sent" in beside and "disconnected" in beside, beside
