"""The console page in headless Chromium against the console's web server alone (no ROS): the
server sends the frames a run would, and the page must show what they say.

Buttons enabled by state (E-STOP always), a refused command shown beside its button, the fidelity
figures of ``/diagnostics`` in their readout slot, stale marking and the supervisor's silence, and
the runs list rebuilt only when it changes (a click on a run then opens it).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from msgs_py import console_protocol as protocol
from tests.test_console_browser import CHROMIUM_ARGS, chromium  # noqa: F401  (the fixture)


class _FakeRun:
    """A console server whose commands are all refused by a fake supervisor."""

    def __init__(self, runs_dir: Path) -> None:
        from ros_nodes.console.server import ConsoleServer

        self.commands: list[str] = []

        def on_command(command: protocol.Command, reply: Any) -> None:
            self.commands.append(command.name)
            reply(protocol.reply_frame(command.name, command.request_id, False, "fake refusal"))

        self.server = ConsoleServer(
            host="127.0.0.1",
            port=0,
            token=None,
            runs_dir=runs_dir,
            hello=lambda read_only: protocol.hello_frame(
                read_only=read_only,
                mode="feedback",
                clock="realtime",
                limits={"heave": [-0.1, 0.1], "pitch": [-0.2, 0.2]},
                reference=None,
                duration_s=2.0,
                heartbeat_s=2.0,
            ),
            on_command=on_command,
        )
        self.port = self.server.start()
        self.url = f"http://127.0.0.1:{self.port}/"

    def status(self, state: str, **kwargs: Any) -> None:
        fields: dict[str, Any] = {"reason": "", "nodes": {}, "values": {}, **kwargs}
        frame = protocol.status_frame(
            state,
            fields.pop("reason"),
            fields.pop("nodes"),
            fields.pop("values"),
            **fields,
        )
        self.server.broadcast(frame, status=True)


def _node(age_s: float = 0.1, stale: bool = False) -> dict[str, Any]:
    return {"level": 0, "message": "ok", "age_s": age_s, "stale": stale}


@pytest.fixture
def fake(tmp_path: Path) -> Any:
    run = _FakeRun(tmp_path)
    yield run
    run.server.stop()


@pytest.fixture
def page(chromium, fake):  # noqa: F811  (the fixture of the browser tests)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.on("dialog", lambda dialog: dialog.accept())
            page.goto(fake.url)
            page.wait_for_function("window.consoleStats.frames > 0", timeout=30000)
            yield page
        finally:
            browser.close()


def _enabled(page: Any) -> dict[str, bool]:
    return {
        name: page.locator(f"#{name}").is_enabled() for name in ("arm", "start", "stop", "estop")
    }


def _wait_state(page: Any, state: str) -> None:
    page.wait_for_function(
        f"document.querySelector('#state').textContent === {json.dumps(state)}", timeout=10000
    )


def test_buttons_follow_the_state_and_e_stop_is_always_enabled(fake, page):
    expected = {
        "idle": {"arm": True, "start": False, "stop": False, "estop": True},
        "armed": {"arm": False, "start": True, "stop": True, "estop": True},
        "running": {"arm": False, "start": False, "stop": True, "estop": True},
        "fault": {"arm": False, "start": False, "stop": False, "estop": True},
    }
    for state, buttons in expected.items():
        fake.status(state, nodes={"supervisor": _node()}, supervisor_age_s=0.1)
        _wait_state(page, state)
        assert _enabled(page) == buttons, state


def test_a_refused_command_is_an_alarm_beside_its_button(fake, page):
    fake.status("idle", nodes={"supervisor": _node()}, supervisor_age_s=0.1)
    _wait_state(page, "idle")
    page.click("#arm")
    page.wait_for_function("window.consoleStats.replies.length > 0", timeout=10000)
    alarm = page.locator("#arm-alarm")
    assert alarm.inner_text() == "refused: fake refusal"
    assert "refused" in (alarm.get_attribute("class") or "")
    assert fake.commands == ["arm"]


def test_the_fidelity_figures_of_diagnostics_fill_their_readout(fake, page):
    assert page.locator("#ro-fidelity").inner_text() == "--"  # the slot, empty
    values = {
        "aeroelastic_model.fidelity_root_moment_pct": "3.14159",
        "aeroelastic_model.fidelity_verdict": "faithful",
        "aeroelastic_model.steps": "12",
    }
    fake.status("running", nodes={"supervisor": _node()}, values=values, supervisor_age_s=0.1)
    page.wait_for_function(
        "document.querySelector('#ro-fidelity').textContent.includes('verdict')", timeout=10000
    )
    text = page.locator("#ro-fidelity").inner_text()
    assert "root_moment_pct 3.142 %" in text, text  # 4 digits, the unit of the _pct suffix
    assert "verdict faithful" in text, text
    assert "steps" not in text


def test_a_silent_supervisor_and_a_silent_node_are_marked_stale(fake, page):
    fake.status(
        "running",
        nodes={"supervisor": _node(3.5, stale=True), "recorder": _node(2.5, stale=True)},
        supervisor_age_s=3.5,
        stale=["supervisor", "recorder", "data"],
    )
    _wait_state(page, "lost")
    assert "supervisor not heard for 3.5 s" in page.locator("#reason").inner_text()
    for lamp in ("supervisor", "data", "stale"):
        assert "alarm" in (page.locator(f"#lamp-{lamp}").get_attribute("class") or ""), lamp
    assert "recorder" in page.locator("#stale-text").inner_text()
    fake.status("running", nodes={"supervisor": _node()}, supervisor_age_s=0.1)
    _wait_state(page, "running")  # heard again: the alarm goes
    assert "ok" in (page.locator("#lamp-supervisor").get_attribute("class") or "")


def test_the_runs_list_is_rebuilt_only_when_it_changes(fake, page, tmp_path: Path):
    run = tmp_path / "feedback-realtime-1"
    run.mkdir()
    (run / "summary.json").write_text(json.dumps({"final_state": "done"}))
    page.wait_for_selector("#runs a", timeout=10000)  # the 2 s poll found it
    page.evaluate("document.querySelector('#runs a').dataset.marked = 'yes'")
    polls = 0
    while polls < 2:  # two more polls of an unchanged list: the same element, still marked
        with page.expect_response("**/api/runs", timeout=10000):
            polls += 1
    assert page.evaluate("document.querySelector('#runs a').dataset.marked") == "yes"
    page.click("#runs a")
    page.wait_for_selector("#run-detail pre", timeout=10000)
    assert json.loads(page.locator("#run-detail pre").inner_text())["final_state"] == "done"


def test_a_console_that_falls_silent_with_its_socket_open_is_an_alarm(fake, page):
    """The console sends a status frame at least every 0.2 s; this fake one sends one only: beyond
    the heartbeat (2 s) the page says the console is not heard."""
    fake.status("running", nodes={"supervisor": _node()}, supervisor_age_s=0.1)
    _wait_state(page, "running")
    assert "ok" in (page.locator("#lamp-link").get_attribute("class") or "")
    page.wait_for_function(
        "document.querySelector('#stale-text').textContent.includes('console not heard')",
        timeout=15000,
    )
    assert "alarm" in (page.locator("#lamp-link").get_attribute("class") or "")
    fake.status("running", nodes={"supervisor": _node()}, supervisor_age_s=0.1)
    page.wait_for_function(
        "document.querySelector('#lamp-link').className.includes('ok')", timeout=10000
    )
    assert "console not heard" not in page.locator("#stale-text").inner_text()
