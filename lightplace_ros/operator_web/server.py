"""The operator page: ``lightplace operator --web [--bind HOST] [--port N]``.

The same operator node as the terminal prompt (``operator_prompt.py``: one
``apply_configuration`` action server, its answered-requests cache, cancel, stop, feedback and
timeout), with a web page as its front end instead of the terminal; the request's rules are
``operator_request.py``'s, the page's state is ``board.py``'s. The page (``static/``: plain
HTML, JS and SVG) follows the state over server-sent events (``/events``) and answers with
``POST /answer``.

Security. By default the server binds 127.0.0.1 and only this machine reaches it; requests
must then name that host (``Host`` header), which keeps a web page elsewhere from reaching it
by DNS rebinding. Any other bind needs a token: a random one, printed at start inside the
page's URL (and as a QR code for a phone); a request without it gets 403. A state-changing
request needs the token in its ``X-Lightplace-Token`` header on every bind (the page sends it;
a form or link from another site cannot). The token keeps out whoever does not have it; it
does not encrypt: anyone who can read the Wi-Fi's traffic (an open network, or a compromised
access point) can read it and answer requests. Use a network you trust, or an SSH tunnel to a
127.0.0.1 bind.
"""
from __future__ import annotations

import asyncio
import hmac
import ipaddress
import json
import secrets
import socket
import sys
import threading
import time
from pathlib import Path

from aiohttp import web

from lightplace_ros.operator_request import Outcome, Placement
from lightplace_ros.operator_web.board import Board, world_json



def _static_dir() -> Path:
    """The page's files: beside this module (a source or pip install), else where setup.py's
    data_files put them (a colcon install: share/lightplace_ros/operator_web/static)."""
    here = Path(__file__).with_name("static")
    if here.is_dir():
        return here
    return Path(sys.prefix) / "share" / "lightplace_ros" / "operator_web" / "static"


STATIC = _static_dir()
TOKEN_HEADER = "X-Lightplace-Token"
DEFAULT_BIND = "127.0.0.1"
DEFAULT_PORT = 8642
#: the topics of another node whose pause the page shows
PAUSE_TOPICS = ("/planner/paused", "/placer/paused")


def is_local(host: str) -> bool:
    """Whether ``host`` is the loopback address only this machine reaches (127.0.0.1, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host) in (ipaddress.ip_address("127.0.0.1"),
                                              ipaddress.ip_address("::1"))
    except ValueError:
        return False


def page_url(bind: str, port: int, token: str | None) -> str:
    host = bind
    if bind in ("0.0.0.0", "::"):   # every interface: the address a phone on the LAN uses
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.connect(("10.255.255.255", 1))   # sends nothing: picks the outgoing interface
                host = s.getsockname()[0]
            except OSError:
                host = socket.gethostname()
    if ":" in host:
        host = f"[{host}]"
    return f"http://{host}:{port}/" + (f"?token={token}" if token else "")


def make_app(board: Board, bind: str, token: str, need_token: bool) -> web.Application:
    """The page's HTTP application over ``board``."""
    wake = {"event": asyncio.Event()}

    def same(given: str) -> bool:
        return hmac.compare_digest(given.encode(), token.encode())

    @web.middleware
    async def guard(request: web.Request, handler):
        header = request.headers.get(TOKEN_HEADER, "")
        if need_token and not (same(request.query.get("token", "")) or same(header)):
            raise web.HTTPForbidden(text="forbidden: this page needs its token (see the URL "
                                         "lightplace operator printed)\n")
        if not need_token and request.host.rsplit(":", 1)[0].strip("[]") not in (
                bind, "localhost", "127.0.0.1", "::1"):
            raise web.HTTPForbidden(text="forbidden: unknown host\n")
        if request.method != "GET" and not same(header):
            raise web.HTTPForbidden(text=(
                f"forbidden: the {TOKEN_HEADER} header is not this page's token\n" if header else
                f"forbidden: an answer needs the {TOKEN_HEADER} header\n"))
        return await handler(request)

    async def index(_request):
        html = (STATIC / "index.html").read_text().replace("{{TOKEN}}", token)
        return web.Response(text=html, content_type="text/html",
                            headers={"Cache-Control": "no-store"})

    async def world(_request):
        return web.json_response(world_json(board.world))

    async def events(request):
        response = web.StreamResponse(headers={"Content-Type": "text/event-stream",
                                               "Cache-Control": "no-store"})
        sent = -1
        try:
            await response.prepare(request)
            while True:
                event = wake["event"]
                state = board.snapshot()
                if state["version"] != sent:
                    sent = state["version"]
                    await response.write(f"data: {json.dumps(state)}\n\n".encode())
                try:
                    await asyncio.wait_for(event.wait(), timeout=15.0)
                except asyncio.TimeoutError:
                    await response.write(b": keep-alive\n\n")
        except (ConnectionError, RuntimeError):
            # the page went away (a phone locked, a tab closed): its stream ends, no traceback
            # (aiohttp raises ClientConnectionResetError, a ConnectionResetError, or a
            # RuntimeError for a transport already closed)
            return response

    async def answer(request):
        try:
            fields = answer_fields(json.loads(await request.text(), object_pairs_hook=_unique))
        except RecursionError:      # nested a few thousand levels deep
            return web.json_response({"taken": False, "message": "bad answer: nested too deep"},
                                     status=400)
        except ValueError as exc:   # json's JSONDecodeError included
            return web.json_response({"taken": False, "message": f"bad answer: {exc}"}, status=400)
        taken, message = board.answer(*fields)
        return web.json_response({"taken": taken, "message": message},
                                 status=200 if taken else 409)

    def woken() -> None:
        wake["event"].set()
        wake["event"] = asyncio.Event()

    app = web.Application(middlewares=[guard])
    app["wake"] = woken
    app.router.add_get("/", index)
    app.router.add_get("/world", world)
    app.router.add_get("/events", events)
    app.router.add_post("/answer", answer)
    app.router.add_static("/static/", STATIC)
    return app


#: an answer's whole-number fields (config id, step, light number): ROS int32, not negative
_ANSWER_INT_MAX = 2**31 - 1


#: the fields an answer may have (the page sends these, ``static/app.js`` ``send``)
ANSWER_FIELDS = ("action", "config_id", "step", "light", "x", "y")


def _unique(pairs) -> dict:
    """A JSON object's pairs as a dict; ValueError for a key given twice (the last would win
    without a word: ``{"action": "confirm", ..., "action": "abort"}``)."""
    out = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"{key!r} is given twice")
        out[key] = value
    return out


def answer_fields(body) -> tuple[str, int, int, int, float, float]:
    """``POST /answer``'s JSON body as ``Board.answer`` takes it (action, config id, step,
    light, x, y), or ValueError saying which field is wrong and what it must be."""
    import math
    if not isinstance(body, dict):
        raise ValueError("expected a JSON object {action, config_id, step, ...}")
    unknown = sorted(str(key) for key in body if key not in ANSWER_FIELDS)
    if unknown:
        raise ValueError(f"unknown field(s) {', '.join(unknown)}; an answer has "
                         f"{', '.join(ANSWER_FIELDS)}"[:200])
    if not isinstance(body.get("action"), str):
        raise ValueError("'action' must be one of confirm, move, abort")

    def whole(name: str, default=None) -> int:
        value = body.get(name, default)
        if value is None:
            raise ValueError(f"{name!r} is missing")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not (isinstance(value, int) or (math.isfinite(value) and value.is_integer())) or \
                not 0 <= value <= _ANSWER_INT_MAX:
            raise ValueError(f"{name!r} must be a whole number in 0..{_ANSWER_INT_MAX}, "
                             f"got {value!r}"[:200])
        return int(value)

    def finite(name: str) -> float:
        value = body.get(name, 0.0)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not math.isfinite(value):
            raise ValueError(f"{name!r} must be a finite number (metres), got {value!r}"[:200])
        return float(value)
    return (body["action"], whole("config_id"), whole("step"), whole("light", 0),
            finite("x"), finite("y"))


class PageServer:
    """The HTTP server in a thread of its own (its own asyncio loop); ``start`` returns the
    port it listens on (``port`` 0: any free one) or raises OSError."""

    def __init__(self, board: Board, bind: str, port: int):
        self.need_token = not is_local(bind)
        self.token = secrets.token_urlsafe(18)
        self.bind, self.port = bind, port
        self.loop = asyncio.new_event_loop()
        self.app = make_app(board, bind, self.token, self.need_token)
        board.notify = lambda: self.loop.call_soon_threadsafe(self.app["wake"])

    def start(self) -> int:
        started = threading.Event()
        failure: list[BaseException] = []

        def serve() -> None:
            asyncio.set_event_loop(self.loop)
            try:
                runner = web.AppRunner(self.app, handle_signals=False, access_log=None)
                self.loop.run_until_complete(runner.setup())
                self.loop.run_until_complete(web.TCPSite(runner, self.bind, self.port).start())
                self.port = runner.addresses[0][1]
            except BaseException as exc:  # noqa: BLE001 - handed to the starting thread
                failure.append(exc)
                started.set()
                return
            started.set()
            self.loop.run_forever()

        threading.Thread(target=serve, name="operator-page", daemon=True).start()
        started.wait()
        if failure:
            raise failure[0]
        return self.port


class WebSession:
    """One request on the page, with the interface the operator node drives (``poll``,
    ``withdraw``, ``stop``)."""

    def __init__(self, board: Board, placement: Placement):
        self.board, self.placement = board, placement
        board.open(placement)

    def poll(self, now: float | None = None) -> Outcome | None:
        outcome = self.board.take()
        if outcome is not None:
            return outcome
        timed_out = self.placement.timed_out(time.monotonic() if now is None else now)
        if timed_out is None:
            return None
        return self.board.close(timed_out, f"configuration {self.placement.config_id}: timeout, "
                                           f"no confirmation: NOT applied")

    def withdraw(self, reason: str) -> Outcome:
        return self.board.close(self.placement.withdraw(reason), (
            f"configuration {self.placement.config_id} withdrawn: {reason}; do NOT place these "
            f"lights"))

    def stop(self, reason: str) -> Outcome:
        return self.board.close(self.placement.stop(reason), (
            f"configuration {self.placement.config_id} NOT applied: {reason}"))


class WebFront:
    """The operator node's front end on the page: serves it, and follows the mission for it."""

    def __init__(self, node, bind: str, port: int):
        from lightplace_msgs.msg import CellPose, Measurement, StepReport
        from nav_msgs.msg import OccupancyGrid
        from std_msgs.msg import String

        from lightplace_ros.nodes.qos import HISTORY, LATCHED

        self.steps = int(node.get_parameter("steps").value)
        self.board = Board(node.world, self.steps)
        self.route: dict[int, int] = {}
        self.measured: dict[int, int] = {}
        self.server = PageServer(self.board, bind, port)
        port = self.server.start()
        url = page_url(bind, port, self.server.token if self.server.need_token else None)
        print(f"operator page: {url}", flush=True)
        if self.server.need_token:
            _print_qr(url)
        node.create_subscription(StepReport, "step_report", self.on_report, HISTORY)
        node.create_subscription(CellPose, "robot_pose", self.on_pose, HISTORY)
        node.create_subscription(Measurement, "measurement", self.on_measurement, HISTORY)
        for topic in PAUSE_TOPICS:
            node.create_subscription(String, topic, lambda m, t=topic: self.on_paused(t, m),
                                     LATCHED)
        for key, topic in (("desired", "desired_map"), ("mean", "belief/mean_map")):
            node.create_subscription(OccupancyGrid, topic,
                                     lambda m, k=key: self.on_map(k, m), LATCHED)

    def open(self, placement: Placement, robot_cell, title: str) -> WebSession:
        return WebSession(self.board, placement)

    def idle(self) -> None:
        pass   # a page cannot answer while no request is open: the board refuses it

    def on_report(self, msg) -> None:
        left = None if msg.reconfigurations_left < 0 else int(msg.reconfigurations_left)
        self.board.update(step=max(self.board.mission["step"], int(msg.step)),
                          reconfigurations_left=left)

    def on_pose(self, msg) -> None:
        self.route[int(msg.step)] = int(msg.cell)
        self.board.update(robot_cell=int(msg.cell),
                          route=[self.route[s] for s in sorted(self.route)])

    def on_measurement(self, msg) -> None:
        if msg.step > self.steps:   # the final survey's stops
            self.board.update(survey_stop=max(self.board.mission["survey_stop"],
                                              int(msg.step) - self.steps))
            return
        self.measured[int(msg.step)] = int(msg.cell)
        self.board.update(measured=[self.measured[s] for s in sorted(self.measured)])

    def on_paused(self, topic: str, msg) -> None:
        paused = dict(self.board.mission["paused"])
        name = topic.strip("/").split("/")[0]
        if msg.data:
            paused[name] = msg.data
        else:
            paused.pop(name, None)
        self.board.update(paused=paused)

    def on_map(self, key: str, msg) -> None:
        self.board.update(maps=dict(self.board.mission["maps"], **{key: list(msg.data)}))


def _print_qr(url: str) -> None:
    """The URL as a QR code in the terminal, for a phone's camera."""
    import segno
    segno.make(url, error="m").terminal(out=sys.stdout, compact=True)
    sys.stdout.flush()


def main(args, bind: str = DEFAULT_BIND, port: int = DEFAULT_PORT) -> int:
    """Run the operator node with the page as its front end (``args``: ROS arguments)."""
    from lightplace_ros.nodes._spin import NodeFinished, run_node
    from lightplace_ros.operator_prompt import _make_node

    def front(node):
        try:
            return WebFront(node, bind, port)
        except OSError as exc:
            raise NodeFinished(1, f"cannot serve the operator page on {bind}:{port}: "
                                  f"{exc.strerror or exc}") from None

    return run_node(lambda **options: _make_node(front_factory=front, **options), args)
