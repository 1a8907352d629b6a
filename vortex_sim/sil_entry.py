"""Console script ``vortex-sil``: the launcher (:mod:`vortex_sim.sil`) imported first.

Importing the launcher (numpy, scipy, the scenario and world modules) takes seconds on a slow
machine, and a Ctrl-C meanwhile would end it with a KeyboardInterrupt traceback before any of
its own signal handling exists. Interrupted there, it says so in the launcher's one line and
exits 130, as an interrupted run does; nothing has started yet."""
from __future__ import annotations

import sys
from typing import Sequence

PROG = "vortex-sil"


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``vortex-sil``."""
    try:
        from vortex_sim.sil import main as sil_main
    except KeyboardInterrupt:
        args = sys.argv[1:] if argv is None else list(argv)
        no_bag = " before the recorder had begun: no bag" if "--record" in args else ""
        print(f"{PROG}: error: interrupted{no_bag}", file=sys.stderr)
        return 130
    return sil_main(argv)
