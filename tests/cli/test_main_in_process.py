"""``tui.cli.main.main`` called by a program that goes on (a test, a script): what the command
line sets for itself is put back when it returns."""

from __future__ import annotations

import signal
import warnings

from tui.cli.main import main


def test_main_puts_back_the_sigterm_handler_and_pythons_warning_display(capsys):
    """Regression: each call left its SIGTERM handler (raising the command's ``_Terminated``) and
    its one-line warning display installed, so a SIGTERM to the caller later raised a
    ``KeyboardInterrupt`` of the command's wherever it landed (in a test worker, inside a weakref
    callback, reported as unraisable), and the caller's warnings lost their source lines."""
    handler, display = signal.getsignal(signal.SIGTERM), warnings.showwarning
    assert main(["plugins"]) == 0
    assert "franke" in capsys.readouterr().out
    assert signal.getsignal(signal.SIGTERM) is handler
    assert warnings.showwarning is display

