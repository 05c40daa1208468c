"""What the commands show while they work: status lines, progress bars, long lists, run folders.

stdout carries only the result (a summary, or the ``--json`` object, which therefore stays
valid whatever the verbosity); status lines, node output and progress bars go to stderr.
``-q`` silences status lines and bars; a bar is drawn only when stderr is a terminal.
"""
from __future__ import annotations

import contextlib
import shutil
import sys
import tempfile
from pathlib import Path


def status(args, message: str) -> None:
    """A status line on stderr (not with ``-q``)."""
    if not args.quiet:
        print(message, file=sys.stderr, flush=True)


class _NoBar:
    """Counts like a tqdm bar, draws nothing."""

    def __init__(self) -> None:
        self.n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, text: str) -> None:
        pass


@contextlib.contextmanager
def progress_bar(args, total: int, description: str, unit: str):
    """A tqdm bar on stderr when it is a terminal and not ``-q``; else a bar that draws
    nothing. Closed on leaving the block, also on an error."""
    if args.quiet or not sys.stderr.isatty():
        yield _NoBar()
        return
    from tqdm import tqdm
    bar = tqdm(total=total, desc=description, unit=unit, file=sys.stderr, leave=False)
    try:
        yield bar
    finally:
        bar.close()


def abbreviated(values, keep: int = 4) -> str:
    """``0, 1, 2, 3, ..., 97, 98, 99`` for a long list: the first and last ``keep``."""
    values = [str(v) for v in values]
    if len(values) <= 2 * keep + 1:
        return ", ".join(values)
    return ", ".join(values[:keep]) + ", ..., " + ", ".join(values[-keep:])


def add_run_dir_arguments(parser) -> None:
    """``--run-dir`` and ``--keep-run-dir``, for commands that run node processes."""
    parser.add_argument("--run-dir", default=None,
                        help="folder for ROS logs and node outputs, kept (default: a temporary "
                             "folder, removed at the end)")
    parser.add_argument("--keep-run-dir", action="store_true",
                        help="keep the temporary run folder (it is always kept after a failure)")


class RunFolder:
    """Where one run's node logs go; ``failed()`` keeps a temporary one for inspection."""

    def __init__(self, path: Path, temporary: bool, keep: bool):
        self.path, self.temporary, self.keep = path, temporary, keep

    def failed(self) -> None:
        if self.temporary and not self.keep:
            self.keep = True
            print(f"node logs kept in {self.path}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def run_folder(args, prefix: str):
    """The run folder: ``--run-dir`` (created, kept) or a new temporary one, printed, and
    removed at the end unless ``--keep-run-dir`` or the run failed (its logs explain why;
    Ctrl-C is no failure)."""
    from lightplace_ros.cli.checks import output_folder
    if args.run_dir:
        folder = RunFolder(output_folder("--run-dir", args.run_dir), temporary=False, keep=True)
    else:
        folder = RunFolder(Path(tempfile.mkdtemp(prefix=prefix)), temporary=True,
                           keep=args.keep_run_dir)
    status(args, f"run folder {folder.path}" + ("" if folder.keep else
                                                " (removed at the end; --keep-run-dir keeps it)"))
    try:
        yield folder
    except KeyboardInterrupt:
        raise
    except BaseException:
        folder.failed()
        raise
    finally:
        if not folder.keep:
            shutil.rmtree(folder.path, ignore_errors=True)
