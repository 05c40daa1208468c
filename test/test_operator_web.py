"""The operator page as a person meets it (issue 28, "Done means" 1): the real ``lightplace
operator --web`` in a real headless Chromium (over the DevTools protocol), a probe sending
``apply_configuration`` goals as the placer does. Every wait is on a condition."""
from __future__ import annotations

import os
import re
import signal
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("aiohttp")

from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

from lightplace_msgs.action import ApplyConfiguration  # noqa: E402

from lightplace_ros import conversions  # noqa: E402
from lightplace_ros.core.light.lighting import LightConfiguration as Config  # noqa: E402
from lightplace_ros.core.light.scenario import make_scenario  # noqa: E402

from browser_helpers import Browser  # noqa: E402
from field_helpers import (FIELD_PARAMS, START_TIMEOUT, PtyOperator, RosProbe,  # noqa: E402
                           goal_outcome, send_goal)

pytestmark = pytest.mark.timeout(180)
WORLD = make_scenario("field", 1, 0).world
FREE = WORLD.cell_centres[WORLD.free_cells[[0, 40, 80, 120]]]
#: where the page's phone-sized screenshot goes when set (docs/images/operator_page.png)
SCREENSHOT_ENV = "LIGHTPLACE_OPERATOR_SCREENSHOT"


def operator_page(iso, subdir: str, *flags: str) -> PtyOperator:
    command = [str(Path(sys.executable).with_name("lightplace")), "operator", "--web",
               "--port", "0", *flags, "--params-file", str(FIELD_PARAMS)]
    return PtyOperator(command, iso.env, iso.run_dir / subdir)


def page_address(p: RosProbe, op: PtyOperator) -> str:
    p.spin_until(lambda: op.count("operator prompt ready") == 1 or op.proc.poll() is not None,
                 START_TIMEOUT, "operator page started")
    assert op.proc.poll() is None, op.stderr()
    return re.search(r"operator page: (\S+)", op.output).group(1)


def request(positions, config_id: int, step: int) -> ApplyConfiguration.Goal:
    msg = conversions.configuration_to_msg(
        Config(positions=np.asarray(positions, dtype=float), brightness=np.ones(len(positions))),
        config_id, step)
    return ApplyConfiguration.Goal(configuration=msg)


def shown_lights(page) -> list[tuple[float, float]]:
    text = page.js("[...document.querySelectorAll('#lights li span')].map(s => s.textContent)"
                   ".join('\\n')") or ""
    return [(float(x), float(y)) for x, y in re.findall(r"x = ([-\d.]+) m, y = ([-\d.]+) m", text)]


def tap_map(page, x: float, y: float) -> None:
    """Tap the map where the point (x, y) metres is drawn."""
    page.js("document.getElementById('map').scrollIntoView({block: 'center'})")
    px, py = page.js(f"(() => {{ const p = new DOMPoint(sx({x}), sy({y})).matrixTransform("
                     f"document.getElementById('map').getScreenCTM()); return [p.x, p.y]; }})()")
    page.tap(px, py)


@pytest.fixture
def probe():
    p = RosProbe("probe_operator_web")
    yield p
    p.close()


@pytest.fixture
def browser(tmp_path):
    b = Browser(tmp_path / "chromium")
    yield b
    b.close()


def test_the_page_shows_confirms_moves_refuses_stale_and_withdraws(ros_isolation, probe,
                                                                    browser):
    op = operator_page(ros_isolation, "page")
    try:
        url = page_address(probe, op)
        assert url.startswith("http://127.0.0.1:") and "token" not in url
        client = ActionClient(probe.node, ApplyConfiguration, "apply_configuration")
        first = browser.page(url)
        second = browser.page(url)
        # the request as shown: id, step, every light with its number and metres
        handle = send_goal(probe, client, request(FREE, config_id=3, step=5))
        for page in (first, second):
            probe.spin_until(lambda: "Configuration 3 (step 5)" in page.text("request-title"),
                             20.0, "the request on the page")
        assert shown_lights(first) == [(float(f"{x:.2f}"), float(f"{y:.2f}")) for x, y in FREE]
        assert first.text("confirm") == "Confirm configuration 3: all lights stand as shown"
        assert first.js("document.querySelectorAll('#map g.light').length") == 4
        assert first.js("document.querySelectorAll('#map .obstacle').length") == len(WORLD.obstacles)
        probe.spin_until(lambda: re.search(r"waiting [1-9]\d* s", first.text("waited")), 10.0,
                         "seconds waited counting")
        # placed elsewhere: inside an obstacle refused like `m`, then a free spot taken
        box = WORLD.obstacles[0]
        first.tap_element("#move-3")
        probe.spin_until(lambda: "light 3" in first.text("hint"), 10.0, "the tap hint")
        tap_map(first, box.cx, box.cy)
        probe.spin_until(lambda: "would be inside an obstacle" in first.text("message"), 10.0,
                         "the refusal")
        target = WORLD.cell_centres[WORLD.free_cells[60]] + (0.07, -0.04)
        first.tap_element("#move-2")
        tap_map(first, *target)
        for page in (first, second):
            probe.spin_until(lambda: "(reported)" in page.text("lights"), 10.0,
                             "the move shown on both pages")
        reported = shown_lights(first)[1]
        assert np.allclose(reported, target, atol=0.03) and shown_lights(second)[1] == reported
        if os.environ.get(SCREENSHOT_ENV):
            first.js("window.scrollTo(0, 0)")
            first.screenshot(Path(os.environ[SCREENSHOT_ENV]))
        # the second page loses its connection: it keeps showing configuration 3 ...
        second.js("events.close()")
        first.tap_element("#confirm")
        status, result = goal_outcome(probe, handle, 20.0, "the confirmed result")
        assert status == GoalStatus.STATUS_SUCCEEDED and result.accepted
        assert result.message == (f"confirmed by the operator: light 2 moved to "
                                  f"({reported[0]:.2f}, {reported[1]:.2f})")
        expected = FREE.copy()
        expected[1] = reported
        np.testing.assert_array_equal(conversions.configuration_from_msg(result.applied).positions,
                                      expected)
        # ... and cannot confirm the next request, configuration 4, with it
        handle = send_goal(probe, client, request(FREE, config_id=4, step=9))
        probe.spin_until(lambda: "Configuration 4" in first.text("request-title"), 20.0,
                         "the next request")
        assert "Configuration 3" in second.text("request-title")
        second.tap_element("#confirm")
        probe.spin_until(lambda: "is not the open request" in second.text("message"), 10.0,
                         "the stale page refused")
        assert not handle.get_result_async().done()
        # a cancelled goal withdraws the request from the page
        cancel = handle.cancel_goal_async()
        status, result = goal_outcome(probe, handle, 20.0, "the canceled result")
        assert cancel.done() and status == GoalStatus.STATUS_CANCELED and not result.accepted
        probe.spin_until(lambda: "withdrawn" in first.text("last"), 10.0, "withdrawal shown")
        assert "do NOT place these lights" in first.text("last")
        assert first.js("document.getElementById('request').hidden") is True
        # two live pages: the first answer wins, the other sees it and cannot answer again
        third = browser.page(url)
        handle = send_goal(probe, client, request(FREE, config_id=5, step=12))
        for page in (first, third):
            probe.spin_until(lambda: "Configuration 5" in page.text("request-title"), 20.0,
                             "request 5 on both pages")
        third.js("events.close()")       # it keeps its buttons, as a slow phone would
        first.tap_element("#abort")
        status, result = goal_outcome(probe, handle, 20.0, "the aborted result")
        assert status == GoalStatus.STATUS_ABORTED and result.message == "aborted by the operator"
        third.tap_element("#confirm")
        probe.spin_until(lambda: "aborted by the operator" in third.text("message"), 10.0,
                         "the second answer refused with the first one")
        # Ctrl-C: exit 130, as every command
        op.proc.send_signal(signal.SIGINT)
        probe.spin_until(lambda: op.proc.poll() is not None, 30.0, "the page server to exit")
        assert op.proc.returncode == 130, op.stderr()
    finally:
        op.close()


def _status(url: str, method: str = "GET", headers: dict | None = None) -> int:
    req = urllib.request.Request(url, method=method, headers=headers or {},
                                 data=b"{}" if method == "POST" else None)
    try:
        with urllib.request.urlopen(req, timeout=10) as response:
            return response.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_another_bind_needs_the_token_and_a_second_server_refuses(ros_isolation, probe, browser):
    op = operator_page(ros_isolation, "token", "--bind", "127.0.0.2")
    try:
        url = page_address(probe, op)
        token = re.search(r"\?token=(\S+)", url).group(1)
        base = url.split("?")[0]
        assert base.startswith("http://127.0.0.2:") and len(token) >= 20
        assert "\u2580" in op.output or "\u2584" in op.output or "\u2588" in op.output  # the QR
        assert _status(base) == 403 and _status(base + "events") == 403
        assert _status(base + "?token=wrong") == 403
        assert _status(url) == 200
        answer = base + f"answer?token={token}"
        assert _status(answer, "POST") == 403          # the URL's token alone changes nothing
        assert _status(answer, "POST", {"X-Lightplace-Token": token,
                                        "Content-Type": "application/json"}) == 400
        # the page with its token works in the browser
        client = ActionClient(probe.node, ApplyConfiguration, "apply_configuration")
        handle = send_goal(probe, client, request(FREE, config_id=0, step=0))
        page = browser.page(url)
        probe.spin_until(lambda: "Configuration 0" in page.text("request-title"), 20.0,
                         "the request on the token page")
        page.tap_element("#confirm")
        status, result = goal_outcome(probe, handle, 20.0, "confirmed")
        assert status == GoalStatus.STATUS_SUCCEEDED and result.accepted
        # a page without the token is refused
        bare = browser.page(base)
        probe.spin_until(lambda: "forbidden" in (bare.js("document.body?.innerText") or ""), 10.0,
                         "the page without its token refused")
        # one operator server at a time
        second = operator_page(ros_isolation, "second")
        try:
            probe.spin_until(lambda: second.proc.poll() is not None, START_TIMEOUT,
                             "the second server to give up")
            assert second.proc.returncode == 1
            lines = second.stderr().strip().splitlines()
            assert len(lines) == 1 and "another operator already serves" in lines[0], lines
        finally:
            second.close()
    finally:
        op.close()
