"""The error boundary of the ``lightplace`` command: how every subcommand fails.

An expected error is one line on stderr, ``lightplace <command>: <message>``, that names the
bad value and what is allowed, and the exit code says whose fault it was: 2 for a usage error
(a flag, a level file, a graph file: fix the input and run again), 1 for a runtime error (a
node died, a bag is corrupt, a file could not be written). A traceback appears only with
``--debug``. Ctrl-C (and SIGTERM, SIGHUP: a closed terminal) run the clean-up of whatever was
running, then exit 130 (143, 129) with one line. A pipe closed early (``lightplace bag-info x | head -1``) ends quietly.

The exception classes are named as strings so that this module imports nothing heavy: the
boundary must not pay for numpy or rclpy before the command that needs them runs.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import traceback

EXIT_RUNTIME = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE
#: signals that stop a command as Ctrl-C does (its clean-up runs), each with its exit line
STOP_SIGNALS = {signal.SIGTERM: "terminated", signal.SIGHUP: "hung up"}
#: an error line longer than this is cut (a value quoted from a huge input file)
MAX_MESSAGE_CHARS = 500

#: expected errors (``module.Class``, subclasses included) -> exit code
EXPECTED_ERRORS = {
    "lightplace_ros.cli.boundary.UsageError": EXIT_USAGE,
    "lightplace_ros.core.settings.MissionError": EXIT_USAGE,
    "lightplace_ros.core.light.scenario.ScenarioError": EXIT_USAGE,
    "lightplace_ros.core.decision.trigger.TriggerError": EXIT_USAGE,
    "lightplace_ros.launcher.GraphError": EXIT_USAGE,
    "lightplace_ros.cli.boundary.CommandFailed": EXIT_RUNTIME,
    "lightplace_ros.core.field.calibration.CalibrationError": EXIT_RUNTIME,
    "lightplace_ros.bag.reader.BagError": EXIT_RUNTIME,
    "lightplace_ros.launcher.NodeFailed": EXIT_RUNTIME,
    "builtins.TimeoutError": EXIT_RUNTIME,
}


class UsageError(ValueError):
    """The command line asks for something that cannot be done (exit 2)."""


class CommandFailed(RuntimeError):
    """The command started but could not finish (exit 1)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where the program is so that clean-up runs as for Ctrl-C."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signum)
        self.signum = signum


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose mistakes are UsageErrors (one line via the boundary) instead of
    a usage block and ``sys.exit(2)``, and whose help shows every default."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        raise UsageError(f"{message} (see {self.prog} --help)")

    def parse_known_args(self, args=None, namespace=None):
        namespace, rest = super().parse_known_args(args, namespace)
        self._refuse_blank_values(namespace)
        return namespace, rest

    def _refuse_blank_values(self, namespace) -> None:
        """A text value given as '' or blanks (``--run-dir ''``, ``--params-file ' '``, a
        bag ``''``) is refused: read as a path it is the current folder, read as a name it
        matches nothing, and an empty one would be taken for "not given". An option whose
        help says what ``''`` means (``--figure '' for none``) keeps it."""
        for action in self._actions:
            if (action.type not in (None, str) or action.nargs in (0, argparse.REMAINDER)
                    or isinstance(action, argparse._SubParsersAction)
                    or "''" in (action.help or "")):
                continue
            value = getattr(namespace, action.dest, None)
            if value == action.default:
                continue
            for item in value if isinstance(value, list) else [value]:
                if isinstance(item, str) and not item.strip():
                    name = "/".join(action.option_strings) or action.dest
                    self.error(f"argument {name}: must not be empty, got {item!r}")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Appends ``(default: X)`` to an option's help unless it has no meaningful default (None,
    empty, a flag without a value) or its help already says what the default is."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (default is None or default is argparse.SUPPRESS or default == [] or action.nargs == 0
                or "default" in text):
            return text
        return f"{text} (default: %(default)s)"


def _expected_exit_code(exc: BaseException) -> int | None:
    for cls in type(exc).__mro__:
        code = EXPECTED_ERRORS.get(f"{cls.__module__}.{cls.__qualname__}")
        if code is not None:
            return code
    return None


def _message(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    return str(exc) or type(exc).__name__


@contextlib.contextmanager
def _stop_signals_as_interrupt(received: list[int]):
    """SIGTERM and SIGHUP raise Terminated (a KeyboardInterrupt) while the command runs; each
    one is also appended to ``received``: a C extension that runs Python's signal handlers
    itself (Ray's ``ray.wait``) may turn what the handler raised into a plain
    KeyboardInterrupt, which must still end as the signal that came."""
    def handler(signum, frame):
        received.append(signum)
        raise Terminated(signum)
    try:
        previous = {signum: signal.signal(signum, handler) for signum in STOP_SIGNALS}
    except ValueError:   # not the main thread (e.g. called from a test's worker thread)
        yield
        return
    try:
        yield
    finally:
        for signum, handler_before in previous.items():
            signal.signal(signum, handler_before)


def _silence_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush of the
    buffered rest does not fail again with an 'Exception ignored' message."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def run_guarded(prog: list[str], body, debug: bool) -> int:
    """Run ``body()`` (returns the exit code) inside the boundary. ``prog`` holds the name
    for messages (``lightplace`` until the subcommand is known; ``body`` may update it)."""
    def fail(message: str, code: int) -> int:
        if debug:
            traceback.print_exc()
        if len(message) > MAX_MESSAGE_CHARS:
            message = message[:MAX_MESSAGE_CHARS] + " ..."
        print(f"{prog[0]}: {message}", file=sys.stderr, flush=True)
        return code

    received: list[int] = []
    try:
        with _stop_signals_as_interrupt(received):
            return int(body() or 0)
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt as stop:
        signum = stop.signum if isinstance(stop, Terminated) else (received or [0])[0]
        if signum in STOP_SIGNALS:
            return fail(STOP_SIGNALS[signum], 128 + signum)
        return fail("interrupted", EXIT_INTERRUPTED)
    except MemoryError:
        return fail("out of memory (a smaller grid or fewer steps may fit)", EXIT_RUNTIME)
    except Exception as exc:  # noqa: BLE001 - this is the boundary: every error ends here
        code = _expected_exit_code(exc)
        if code is not None:
            return fail(_message(exc), code)
        if isinstance(exc, OSError):
            return fail(_message(exc), EXIT_RUNTIME)
        first_line = (str(exc).splitlines() or [""])[0]
        return fail(f"internal error: {type(exc).__name__}: {first_line}"
                    + ("" if debug else " (--debug shows the traceback)"), EXIT_RUNTIME)
