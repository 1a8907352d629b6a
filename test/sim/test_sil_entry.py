"""vortex-sil's console entry (vortex_sim/sil_entry.py): a Ctrl-C while the launcher itself is
still importing is one line and exit 130, not a KeyboardInterrupt traceback (the SIL test of
it, test_faults.py's early stop at 2.6 s, met that window on a slow machine)."""
from __future__ import annotations

import builtins

import pytest

from vortex_sim import sil_entry


@pytest.mark.parametrize("argv, line", [
    (["--scenario", "path_a", "--record", "x.mcap"],
     "vortex-sil: error: interrupted before the recorder had begun: no bag"),
    (["--scenario", "path_a"], "vortex-sil: error: interrupted")])
def test_a_ctrl_c_while_the_launcher_imports_is_one_line_and_exit_130(monkeypatch, capsys,
                                                                       argv, line):
    real = builtins.__import__

    def interrupted(name, *args, **kwargs):
        if name == "vortex_sim.sil":
            raise KeyboardInterrupt
        return real(name, *args, **kwargs)
    monkeypatch.setattr(builtins, "__import__", interrupted)
    assert sil_entry.main(argv) == 130
    out = capsys.readouterr()
    assert out.err.splitlines() == [line] and out.out == ""
