"""What a field run folder knows about itself: its record and its lock (issue 36).

``run_record.yaml`` says what the folder is and which run it holds: its kind (``field`` or
``rehearsal``: the other command refuses it), its run id (every checkpoint of the run carries
it), the SHA-256 of the settings it started with (``params.yaml``, ``run.yaml``: an edit after
the start is refused), where its copied files came from and what they were then (a resume says
when an original changed since), and every start it has had (start numbers come from here,
never from counting bags). A folder made before the record existed is judged by its
``run.yaml``.

``run.lock`` is held (``fcntl.flock``, on a file the command keeps open) while a graph runs on
the folder: a second start is refused naming the holder written into it; the lock of a process
that died is freed by the kernel, so the next start takes it over and says so.
"""
from __future__ import annotations

import datetime as _dt
import fcntl
import hashlib
import json
import os
import re
import secrets
import shutil
import socket
from dataclasses import dataclass, field
from pathlib import Path

RECORD_FILE = "run_record.yaml"
LOCK_FILE = "run.lock"
KINDS = ("field", "rehearsal")
#: the command that starts each kind of run
COMMAND_OF = {"field": "lightplace field", "rehearsal": "lightplace rehearse"}


class RunFolderError(ValueError):
    """A run folder that cannot be started on (the message says why)."""


def file_hash(path: str | Path) -> str:
    """SHA-256 of a file's bytes ('' when it cannot be read)."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return ""


def new_run_id(now: _dt.datetime | None = None) -> str:
    """A run id: the start time and a random tag (no seeded stream: it changes no result)."""
    return f"{(now or _dt.datetime.now()).strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(4)}"


def read_record(folder: Path) -> dict | None:
    """The folder's record, None for a folder made before records existed."""
    path = folder / RECORD_FILE
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path} cannot be read ({exc})") from None
    if not isinstance(data, dict) or data.get("kind") not in KINDS:
        raise RunFolderError(f"{path} is not a run record (no kind field|rehearsal)")
    return data


def write_record(folder: Path, record: dict) -> None:
    """Write the record (JSON, which YAML reads too) whole, then rename it into place."""
    path = folder / RECORD_FILE
    spare = path.with_name(path.name + ".new")
    spare.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    os.replace(spare, path)


def folder_kind(folder: Path, record: dict | None, options: dict | None) -> str:
    """``field`` or ``rehearsal``: the record's, else (an older folder) what ``run.yaml``'s
    options say. Raises RunFolderError when neither tells."""
    if record is not None:
        return record["kind"]
    rehearsal = (options or {}).get("rehearsal")
    if not isinstance(rehearsal, bool):
        raise RunFolderError(f"{folder}: cannot tell a field run from a rehearsal (no "
                             f"{RECORD_FILE}, and run.yaml has no rehearsal: true/false)")
    return "rehearsal" if rehearsal else "field"


def check_kind(folder: Path, kind: str, wanted: str) -> None:
    """Refuse a folder of the other kind, naming the command that resumes it."""
    if kind != wanted:
        what = {"field": "a field run's (the real robot)", "rehearsal": "a rehearsal's "
                "(the stand-ins)"}
        raise RunFolderError(f"{folder} is {what[kind]} run folder, not {what[wanted]}: "
                             f"resume it with {COMMAND_OF[kind]} --resume {folder}")


def check_kind_of(folder: Path, wanted: str) -> None:
    """:func:`check_kind` on the folder's record or ``run.yaml`` (a folder that is neither is
    left to ``prepare_run`` to refuse)."""
    import yaml
    record = read_record(folder)
    if record is None:
        try:
            options = yaml.safe_load((folder / "run.yaml").read_text(encoding="utf-8"))
        except (OSError, ValueError, yaml.YAMLError):
            return
        if not isinstance(options, dict):
            return
    check_kind(folder, folder_kind(folder, record, None if record else options), wanted)


def start_number(folder: Path, record: dict | None) -> int:
    """The next start's number: one after the record's starts, and after every start whose
    bag or logs are in the folder (a start that never got into the record still keeps its
    logs), so no ``logs/start_N`` is ever written twice."""
    seen = [int(s.get("start", 0)) for s in (record or {}).get("starts", [])]
    for bag in folder.glob("bag_*.mcap"):
        head = bag.name.removeprefix("bag_").split(".")[0]
        if head.isdigit():
            seen.append(int(head))
    for logs in (folder / "logs").glob("start_*"):
        tail = logs.name.removeprefix("start_")
        if tail.isdigit():
            seen.append(int(tail))
    return max(seen, default=0) + 1


def holder_identity(command: str) -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname(), "command": command,
            "since": _dt.datetime.now().isoformat(timespec="seconds")}


def describe_holder(holder: dict) -> str:
    return (f"pid {holder.get('pid', '?')} on {holder.get('host', '?')} "
            f"({holder.get('command', '?')}, since {holder.get('since', '?')})")


@dataclass
class RunLock:
    """The lock of a run folder, held while the file stays open (:meth:`release` frees it)."""
    path: Path
    fd: int
    #: the holder whose lock was taken over (it died without releasing), or None
    taken_over: dict | None = None
    holder: dict = field(default_factory=dict)

    def release(self) -> None:
        if self.fd >= 0:
            try:
                os.ftruncate(self.fd, 0)
            except OSError:
                pass
            os.close(self.fd)   # closing the file frees the flock
            self.fd = -1


def _read_holder(fd: int) -> dict:
    try:
        raw = os.pread(fd, 4096, 0)
        data = json.loads(raw.decode("utf-8", "replace")) if raw.strip() else {}
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def acquire_lock(folder: Path, command: str) -> RunLock:
    """Lock ``folder`` for this process, or raise RunFolderError naming the live holder. A
    lock file left with a holder in it but no lock on it (its process died) is taken over."""
    path = folder / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise RunFolderError(f"cannot lock {folder}: {exc.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = _read_holder(fd)
        os.close(fd)
        raise RunFolderError(f"{folder} is in use: a graph runs on it, started by "
                             f"{describe_holder(holder)}; wait for it to end or stop it "
                             f"first") from None
    left = _read_holder(fd)
    holder = holder_identity(command)
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(holder).encode("utf-8"), 0)
    return RunLock(path, fd, left or None, holder)


# --- what defines the run: the settings' hashes, the copied level, the checkpoints -----------
#: the files of a run folder that define the run: edited after the start, it is another run
SETTINGS_FILES = ("params.yaml", "run.yaml")
_LEVEL_LINE = re.compile(r"^(\s*level:[ \t]*)([^#\n]*?)([ \t]*#.*)?$", re.M)


def level_file(value) -> Path | None:
    """The file a ``level`` parameter names, None for a built-in level (code, no file)."""
    from lightplace_ros.core.light.scenario import LEVEL_DIR, LEVELS
    if not isinstance(value, str) or not value or value in LEVELS:
        return None
    path = Path(value).expanduser()
    if not path.exists() and (LEVEL_DIR / f"{value}.yaml").is_file():
        path = LEVEL_DIR / f"{value}.yaml"
    return path.resolve() if path.is_file() else None


def copy_levels(folder: Path, params_path: Path) -> list[dict]:
    """Copy every level file ``params_path`` names into ``folder`` (``level.yaml``,
    ``level_2.yaml``, ...) and point its ``level:`` lines at the copies (comments kept), so
    an edit of the original after the start cannot change the run's room. Returns
    ``[{source, copy, sha256}]``."""
    import yaml
    text = params_path.read_text(encoding="utf-8")
    copies: dict[str, dict] = {}

    def replace(match: re.Match) -> str:
        try:
            value = yaml.safe_load(match.group(2)) if match.group(2).strip() else None
        except yaml.YAMLError:
            return match.group(0)
        source = level_file(value)
        if source is None or source.parent == folder:
            return match.group(0)
        if str(source) not in copies:
            name = "level.yaml" if not copies else f"level_{len(copies) + 1}.yaml"
            shutil.copyfile(source, folder / name)
            copies[str(source)] = {"source": str(source), "copy": name,
                                   "sha256": file_hash(source)}
        copy = folder / copies[str(source)]["copy"]
        return f"{match.group(1)}{json.dumps(str(copy))}{match.group(3) or ''}"

    changed = _LEVEL_LINE.sub(replace, text)
    if changed != text:
        params_path.write_text(changed, encoding="utf-8")
    return list(copies.values())


def settings_hashes(folder: Path, levels: list[dict]) -> dict:
    return {name: file_hash(folder / name)
            for name in (*SETTINGS_FILES, *(level["copy"] for level in levels))}


def new_record(folder: Path, kind: str, params_source: Path, levels: list[dict],
               now: _dt.datetime | None = None) -> dict:
    """The record of a run folder just made (its settings written, its levels copied)."""
    return {"kind": kind, "run_id": new_run_id(now),
            "created": (now or _dt.datetime.now()).isoformat(timespec="seconds"),
            "sources": [{"source": str(Path(params_source).resolve()), "copy": "params.yaml",
                         "sha256": file_hash(params_source)}, *levels],
            "settings": settings_hashes(folder, levels), "starts": []}


def adopted_record(folder: Path, kind: str) -> dict:
    """The record of a folder made before records existed (no run id: its checkpoints carry
    none; its settings as they are now)."""
    return {"kind": kind, "run_id": "", "adopted": True, "sources": [],
            "settings": {name: file_hash(folder / name) for name in SETTINGS_FILES},
            "starts": []}


def check_settings(folder: Path, record: dict) -> list[str]:
    """Refuse a folder whose settings were edited after its start; the lines to say about
    originals that changed since (the run keeps its copies)."""
    for name, digest in (record.get("settings") or {}).items():
        if file_hash(folder / name) != digest:
            raise RunFolderError(f"{folder / name} was edited after the run started: a resumed "
                                 f"run is the run that stopped; undo the edit, or start a new "
                                 f"run with the changed settings")
    notes = []
    for source in record.get("sources") or []:
        now = file_hash(source["source"])
        if now != source["sha256"]:
            what = "is gone" if not now else "changed"
            notes.append(f"{source['source']} {what} since this run started: the run keeps "
                         f"its copy {folder / source['copy']}")
    return notes


def check_checkpoints(folder: Path, run_id: str) -> list[str]:
    """The names of the folder's checkpoints, each checked to be an intact record of run
    ``run_id`` ('' = a folder from before run ids: not checked); RunFolderError when there are
    none (a resume would measure the run's steps again) or one is of another run."""
    from lightplace_ros.core.checkpoint import CheckpointError, check_run_id, load_checkpoint
    names = sorted({slot.name.rsplit(".", 1)[0]
                    for slot in (folder / "checkpoints").glob("*.json.[ab]")})
    if not names:
        raise RunFolderError(f"{folder} has no checkpoints (deleted, or the run stopped before "
                             f"its first save): a resume would measure its steps again; start a "
                             f"new run instead")
    for name in names:
        path = folder / "checkpoints" / name
        try:
            data = load_checkpoint(path)
            if run_id and data is not None:
                check_run_id(path, data, run_id)
        except CheckpointError as exc:
            raise RunFolderError(str(exc)) from None
    return names


def record_start(folder: Path, record: dict, start: int, command: str) -> None:
    """Add start ``start`` to the record and write it."""
    record.setdefault("starts", []).append({**holder_identity(command), "start": start})
    write_record(folder, record)
