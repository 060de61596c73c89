"""Hang watchdog for the Python test run: a separate process that turns a hung test into a fast,
explained failure instead of a CI run killed at its time limit with nothing to go on.

    python hang_watchdog.py PYTEST_PID HEARTBEAT_FILE HANG_SECONDS

tests/python/conftest.py starts it and writes HEARTBEAT_FILE (the current test id) at the start of
every test. When one test has run longer than HANG_SECONDS, the watchdog prints, to its stderr (the
test run's), the test id, the Python traceback of every thread of the test process (faulthandler,
on SIGUSR1) and the native stack of every thread of that process and of each of its child
processes (gdb, when installed), then kills them all; the run then fails with that report last.

`dump_stacks(pid)` is also used by tests that run subprocesses with a time limit."""
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path


def descendants(pid: int) -> list[int]:
    """Child processes of pid, recursively (from the parent ids in /proc/*/stat), children before
    grandchildren; never this watchdog process itself (the test process started it)."""
    parent = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        parent[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])  # field 4: ppid (after "(comm)")
    out, todo = [], [pid]
    while todo:
        p = todo.pop(0)
        for child in sorted(c for c, pp in parent.items() if pp == p):
            if child not in out and child != os.getpid():
                out.append(child)
                todo.append(child)
    return out


def command_line(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")[:300]
    except OSError:
        return "?"


def dump_stacks(pid: int, frames: int = 30, timeout: float = 120.0) -> str:
    """Native stacks of every thread of pid (gdb batch mode), or a line saying why not."""
    gdb = shutil.which("gdb")
    if gdb is None:
        return f"(no gdb on PATH: native stacks of process {pid} not available)\n"
    try:
        r = subprocess.run([gdb, "-p", str(pid), "-batch", "-nx", "-ex", "set pagination off",
                            "-ex", f"thread apply all bt {frames}"],
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"(gdb did not finish within {timeout:.0f} s on process {pid})\n"
    keep = [ln for ln in r.stdout.splitlines() if ln.startswith(("Thread ", "#")) or not ln.strip()]
    if not any(ln.startswith("Thread ") for ln in keep):  # e.g. ptrace not permitted here
        why = (r.stderr.strip().splitlines() or ["no stacks printed"])[-1][:200]
        return f"(gdb could not attach to process {pid}: {why})\n"
    return "\n".join(keep) + "\n"


_FRAME = re.compile(r"^#\d+\s+(?:0x[0-9a-f]+ in )?(\S+) \(")


def summary(stacks: str, frames: int = 8) -> list[str]:
    """One line per thread of a dump_stacks() text: its innermost function names, innermost first."""
    out, current = [], None
    for ln in stacks.splitlines():
        if ln.startswith("Thread "):
            current = [ln.split(" (", 1)[0] + ":"]
            out.append(current)
        elif current is not None and len(current) <= frames:
            m = _FRAME.match(ln)
            if m:
                current.append(m.group(1))
    return [" ".join(t[:1]) + " " + " < ".join(t[1:]) for t in out]


def report(pid: int, test_id: str, seconds: float) -> str:
    head = f"===== HANG WATCHDOG: test {test_id!r} has run {seconds:.0f} s (process {pid}) ====="
    lines, short = ["", head], [head]
    for p in [pid] + descendants(pid):
        stacks = dump_stacks(p)
        lines += [f"--- native stacks of process {p}: {command_line(p)}", stacks]
        short += [f"process {p}: {command_line(p)[:120]}"] + ["  " + t for t in summary(stacks)]
    return "\n".join(lines + ["===== HANG WATCHDOG: summary ====="] + short) + "\n"


def main(pid: int, heartbeat: Path, hang_s: float) -> int:
    while True:
        time.sleep(min(5.0, hang_s / 4))
        try:
            os.kill(pid, 0)
        except OSError:
            return 0  # the test run ended
        try:
            started, test_id = heartbeat.read_text().split(" ", 1)
        except (OSError, ValueError):
            continue
        age = time.time() - float(started)
        if age < hang_s:
            continue
        try:
            os.kill(pid, signal.SIGUSR1)  # conftest registered faulthandler on it: Python tracebacks
        except OSError:
            return 0
        time.sleep(2.0)
        text = report(pid, test_id.strip(), age)
        children = descendants(pid)
        for p in [pid] + children:  # the test process first: it must not go on to the next test
            try:
                os.kill(p, signal.SIGKILL)
            except OSError:
                pass
        sys.stderr.write(text)
        sys.stderr.write(f"===== HANG WATCHDOG: killed the test run: {test_id.strip()} exceeded {hang_s:.0f} s "
                         f"(EA_TEST_HANG_S) =====\n")
        sys.stderr.flush()
        return 1


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3])))
