"""Process tags in temporary file names: a live process is alive, a dead or zombie one is not."""

import os
import signal
import subprocess
import sys
import time

from auvcosim.master.procs import _start_time, is_alive, parse_tag, process_tag


def test_this_process_is_alive_and_its_tag_parses():
    pid, start = parse_tag(process_tag())
    assert pid == os.getpid() and is_alive(pid, start)


def test_a_zombie_is_dead_and_a_reaped_process_too():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        start = _start_time(child.pid)
        assert is_alive(child.pid, start)
        os.kill(child.pid, signal.SIGKILL)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:  # not reaped yet: a zombie
            with open(f"/proc/{child.pid}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] == "Z":
                    break
            time.sleep(0.01)
        assert not is_alive(child.pid, start)
    finally:
        child.kill()
        child.wait()
    assert not is_alive(child.pid, start)


def test_a_reused_pid_with_another_start_time_is_not_the_tagged_process():
    pid, start = parse_tag(process_tag(os.getppid()))  # the parent runs; same pid, another start: not it
    assert is_alive(pid, start) and not is_alive(pid, start + 1)
