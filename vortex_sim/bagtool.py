"""vortex-bag: look into a recorded MCAP bag (``info``), repair one whose recorder was killed
(``recover``), draw the summary figure of a recorded run (``plot``), write the report of a run
(``report``: thesis-style figures, metrics.json, summary.md)."""
from __future__ import annotations

from typing import Sequence

from vortex_common.cliutil import ArgumentParser, run_cli
from vortex_msgs_py.bag import BagInfo, info, recover

PROG = "vortex-bag"


def format_info(b: BagInfo) -> str:
    """The ``info`` table: one row per topic, then totals."""
    name_w = max([len("topic")] + [len(t.name) for t in b.topics])
    type_w = max([len("type")] + [len(t.type_name) for t in b.topics])
    lines = [f"file:     {b.path}",
             f"duration: {b.duration_s:.3f} s (log time {b.start_ns * 1e-9:.3f} .. "
             f"{b.end_ns * 1e-9:.3f} s)" if b.message_count else "duration: - (no messages)",
             f"messages: {b.message_count} in {b.chunk_count} chunks",
             "",
             f"{'topic':<{name_w}}  {'type':<{type_w}}  {'count':>8}  {'rate':>9}"]
    for t in b.topics:
        rate = f"{t.count / b.duration_s:7.1f}/s" if b.duration_s > 0 else "-"
        lines.append(f"{t.name:<{name_w}}  {t.type_name:<{type_w}}  {t.count:>8}  {rate:>9}")
    return "\n".join(lines)


def _main(argv: Sequence[str] | None) -> int:
    ap = ArgumentParser(prog=PROG, description="Inspect or repair an MCAP bag of the stack.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="{info,recover,plot,report}")
    p_info = sub.add_parser("info", help="topics, types, counts and duration of a bag")
    p_info.add_argument("file")
    p_rec = sub.add_parser("recover", help="rewrite every intact chunk of a bag whose writer "
                           "was killed (no footer) or that is damaged into a valid bag, and "
                           "say what was skipped")
    p_rec.add_argument("input")
    p_rec.add_argument("output")
    p_plot = sub.add_parser("plot", help="summary metrics and figure of a recorded run (map, "
                            "path errors, heading, speed, depth, thruster forces)")
    p_plot.add_argument("file")
    p_plot.add_argument("figure", help="the .png to write")
    p_rep = sub.add_parser("report", help="figures (map, path errors, heading, speed, wrench, "
                           "thrusters, depth and attitude, mode timelines), metrics.json and "
                           "summary.md of a recorded run; what the bag lacks is skipped and said")
    p_rep.add_argument("file")
    p_rep.add_argument("--out", required=True, help="folder to write to (created)")
    a = ap.parse_args(argv)
    if a.command == "info":
        print(format_info(info(a.file)))
    elif a.command == "plot":
        from pathlib import Path

        from .bag_metrics import bag_figure, bag_metrics, read_run
        from .plots import save
        if not a.figure.endswith(".png"):
            raise ValueError(f"figure: '{a.figure}' should end in .png")
        run = read_run(a.file)
        m = bag_metrics(run)
        save(bag_figure(run, m, Path(a.file).stem), a.figure)
        print(f"{PROG}: cross-track max {m['cross_track_max_m']:.3f} m, heading error max "
              f"{m['heading_error_max_deg']:.1f} deg; figure {a.figure}")
    elif a.command == "report":
        from .report import write_report
        rep = write_report(a.file, a.out)
        print(f"{PROG}: report of {a.file}: {len(rep.figures)} figures, {rep.metrics_file}, "
              f"{rep.summary_file}")
        for name, why in rep.skipped.items():
            print(f"{PROG}: skipped {name}: {why}")
    else:
        counts = recover(a.input, a.output)
        total = sum(counts.values())
        per_topic = ", ".join(f"{n} {c}" for n, c in counts.items())
        print(f"{PROG}: recovered {total} messages into {a.output}: {per_topic}")
        for what in counts.skipped:
            print(f"{PROG}: skipped {what}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``vortex-bag``."""
    return run_cli(PROG, _main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
