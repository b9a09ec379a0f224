"""Child processes for the tests: a console script started as its own process, its pipes
drained by reader threads, killed (its whole process group, for the demo) however the test
ends; and the package copied or installed the way colcon does it."""
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


def script(name):
    path = BIN / name
    if not path.exists():
        found = shutil.which(name)
        if found is None:
            pytest.fail('console script %s not installed (pip install -e .)' % name)
        path = Path(found)
    return str(path)


class Child:
    """A child process whose stdout and stderr are read by threads as they come (a full pipe
    never blocks it) and which is killed on the way out of the ``with`` block, with its
    process group if ``group`` (the demo and its two nodes)."""

    def __init__(self, argv, stdin=False, env=None, group=False):
        self.group = group
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                                     start_new_session=group)
        self._out, self._err = [], []
        self._threads = [threading.Thread(target=self._drain, args=(f, buf), daemon=True)
                         for f, buf in ((self.proc.stdout, self._out),
                                        (self.proc.stderr, self._err))]
        for t in self._threads:
            t.start()

    @staticmethod
    def _drain(f, buf):
        for line in iter(f.readline, b''):
            buf.append(line)

    @property
    def out(self):
        return b''.join(self._out).decode('utf-8', 'replace')

    @property
    def err(self):
        return b''.join(self._err).decode('utf-8', 'replace')

    def write(self, data):
        self.proc.stdin.write(data)
        self.proc.stdin.flush()

    def close_stdin(self):
        self.proc.stdin.close()

    def wait_for(self, pattern, timeout=30.0):
        """Wait until ``pattern`` (a regex) shows in stdout or stderr, or the child exits."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = re.search(pattern, self.out + self.err)
            if m or self.proc.poll() is not None:
                return m
            time.sleep(0.02)
        return None

    def wait(self, timeout=30.0):
        """The exit code; on timeout the child is killed and the test fails."""
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail('%s did not exit within %g s; killed\nstdout:\n%s\nstderr:\n%s'
                        % (self.proc.args[0], timeout, self.out, self.err))
        for t in self._threads:
            t.join(timeout=5)
        return rc

    def stop(self, sig=signal.SIGINT, timeout=30.0):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def kill(self):
        if self.proc.poll() is None:
            if self.group:
                os.killpg(self.proc.pid, signal.SIGKILL)
            else:
                self.proc.kill()
        self.proc.wait()
        if self.group:                  # the demo's nodes, if the demo left any behind
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.kill()
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            if f is not None:
                try:
                    f.close()
                except OSError:
                    pass


def gone(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


REPO = Path(__file__).resolve().parents[2]


def copy_package(dst):
    """The package's own files (what a colcon workspace's src/gib_ros holds) into ``dst``."""
    ignore = shutil.ignore_patterns('__pycache__', '*.egg-info', '.*')
    for name in ('setup.py', 'setup.cfg', 'package.xml'):
        shutil.copy(REPO / name, dst / name)
    for name in ('resource', 'config', 'launch', 'gib_ros'):
        shutil.copytree(REPO / name, dst / name, ignore=ignore)


def install_package(prefix, work, timeout):
    """What colcon's ament_python build does: the package copied to ``work``/src and
    ``setup.py install``-ed into ``prefix`` (asserts that it worked, within ``timeout`` s)."""
    src = work / 'src'
    src.mkdir()
    copy_package(src)
    r = subprocess.run([sys.executable, 'setup.py', '-q', 'build', '--build-base',
                        str(work / 'build'), 'install', '--prefix', str(prefix),
                        '--record', str(work / 'record.txt'),
                        '--single-version-externally-managed'],
                       cwd=src, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr
