"""What every command shares: the entry point's handling of its output stream."""

from __future__ import annotations

import os
import signal
import subprocess
import sys


def test_a_closed_stdout_pipe_ends_the_command_quietly_with_sigpipes_code() -> None:
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader (``| head``) has gone before the command writes
    try:
        result = subprocess.run(
            [sys.executable, "-m", "lcfusion.app.cli", "demo", "--list"],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            timeout=60,
            check=False,
        )
    finally:
        os.close(write_end)
    assert result.returncode == 128 + signal.SIGPIPE
    assert result.stderr == ""
