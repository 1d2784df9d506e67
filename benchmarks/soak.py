"""Soak (benchmark-style, not a test): a long realtime feedback run, memory and losses per node.

Runs ``hybrid-tunnel run feedback --clock realtime`` for ``--minutes`` (default 10) at the default
1 kHz, every node its own process, and reports:

- RSS (``VmRSS`` of ``/proc/PID/status``) of every node process a few seconds into the run and just
  before the stop, the growth, and the samples in between (every ``--sample-period`` s);
- cycles and cycles lost (gaps in the platform's 1 kHz tick stamps, from the run summary);
- recorder losses: for each control topic the stamps that another control topic of the same cycle
  has but this one lacks in the bag (the platform publishes ``/platform/measured`` and
  ``/platform/joint_states`` with one stamp, and every later stage answers with the stamp it got,
  so a stamp missing from one topic only is a message the recorder did not write, while a stamp
  missing from a stage and everything after it is a message the loop lost);
- the recorder backlog from its ``/diagnostics`` values (``messages`` received minus ``durable``,
  i.e. written in completed chunks), largest and last, and the count in its final log line against
  the messages in the bag.

Goals (issue 5): no growth beyond noise, no lost recorded message. Nothing is asserted.

    python benchmarks/soak.py --minutes 10
    python benchmarks/soak.py --minutes 2 --out /tmp/soak
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
import struct
import sys
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_ros_loop

from sim_core.run.timebase import NS_PER_S

STAMPED_TOPICS = (
    "/platform/measured",
    "/platform/joint_states",
    "/balance/wrench",
    "/model/target",
    "/platform/setpoint",
)
CHAIN = ("/platform/measured", "/balance/wrench", "/model/target", "/platform/setpoint")


def header_stamp_ns(cdr: bytes) -> int:
    """Header stamp of a CDR message that starts with ``std_msgs/Header`` (after the 4-byte
    encapsulation header: ``int32 sec, uint32 nanosec``)."""
    little = cdr[1] == 1
    sec, nanosec = struct.unpack("<iI" if little else ">iI", cdr[4:12])
    return sec * NS_PER_S + nanosec


def bag_stamps(bag: Path) -> tuple[dict[str, set[int]], dict[str, int], list[Any]]:
    """Header stamps per stamped topic, message count per topic, the recorder's diagnostics."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from msgs_py.bag.reader import mcap_file

    stamps: dict[str, set[int]] = defaultdict(set)
    counts: dict[str, int] = defaultdict(int)
    recorder_values: list[dict[str, str]] = []
    decoder_factory = DecoderFactory()
    decoders: dict[int, Any] = {}
    with mcap_file(bag).open("rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] += 1
            if channel.topic in STAMPED_TOPICS:
                stamps[channel.topic].add(header_stamp_ns(message.data))
            elif channel.topic == "/diagnostics" and schema is not None:
                decoder = decoders.get(schema.id)
                if decoder is None:
                    decoder = decoder_factory.decoder_for("cdr", schema)
                    decoders[schema.id] = decoder
                for status in decoder(message.data).status:
                    if status.name == "recorder":
                        recorder_values.append({kv.key: kv.value for kv in status.values})
    return stamps, dict(counts), recorder_values


def recorder_losses(stamps: dict[str, set[int]]) -> dict[str, Any]:
    """Per topic: stamps the recorder did not write, and stamps the loop itself lost."""
    measured = stamps.get("/platform/measured", set())
    joint_states = stamps.get("/platform/joint_states", set())
    ticks = measured | joint_states
    last = max(ticks) if ticks else 0
    result: dict[str, Any] = {}
    for topic in STAMPED_TOPICS:
        own = stamps.get(topic, set())
        if topic in ("/platform/measured", "/platform/joint_states"):
            expected = ticks
        else:  # the stage answered if any later stage has the stamp
            later = CHAIN[CHAIN.index(topic) + 1 :]
            expected = set().union(*(stamps.get(t, set()) for t in later)) if later else set()
        # the last few cycles may be in flight at the stop: ignore stamps within 50 ms of the end
        missing = {s for s in expected - own if s < last - 50_000_000}
        result[topic] = len(missing)
    loop_lost = {}
    for upstream, downstream in itertools.pairwise(CHAIN):
        have = stamps.get(upstream, set()) | set().union(
            *(stamps.get(t, set()) for t in CHAIN[CHAIN.index(downstream) :])
        )
        answered = set().union(*(stamps.get(t, set()) for t in CHAIN[CHAIN.index(downstream) :]))
        loop_lost[downstream] = len({s for s in have - answered if s < last - 50_000_000})
    return {"not_recorded": result, "unanswered_by_stage": loop_lost}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="run length")
    parser.add_argument("--sample-period", type=float, default=30.0, help="RSS samples, s")
    parser.add_argument(
        "--out", type=Path, default=None, help="directory of the run (it writes DIR/<run>)"
    )
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    parser.add_argument(
        "--config",
        type=Path,
        default=Path(__file__).resolve().parent / "soak_run.yaml",
        help="run config (default: benchmarks/soak_run.yaml, the default gust run with a 10 s "
        "heave washout; benchmarks/quiet_run.yaml: no gust, ideal platform, for a machine whose "
        "latency exceeds the loop's stability margin)",
    )
    return parser


def _bag_report(out: Path) -> dict[str, Any]:
    """What the bag holds: counts, messages lost (not recorded, unanswered), the recorder's
    backlog and final count; printed as it is found."""
    stamps, counts, recorder_values = bag_stamps(out)
    losses = recorder_losses(stamps)
    backlog = [
        int(v["messages"]) - int(v["durable"])
        for v in recorder_values
        if v.get("messages", "").isdigit() and v.get("durable", "").isdigit()
    ]
    log = out / "logs" / "recorder.log"
    final = (
        re.findall(r"bag finalised: .* \((\d+) messages\)", log.read_text()) if log.exists() else []
    )
    report: dict[str, Any] = {
        "bag_counts": counts,
        "losses": losses,
        "recorder_backlog": {
            "max": max(backlog) if backlog else None,
            "last": backlog[-1] if backlog else None,
            "samples": len(backlog),
        },
        "recorder_final_count": int(final[-1]) if final else None,
        "bag_message_count": sum(counts.values()),
    }
    print(
        f"messages in the bag: {report['bag_message_count']} (recorder's final count "
        f"{report['recorder_final_count']})"
    )
    print(f"not recorded (stamp seen on another topic of the cycle): {losses['not_recorded']}")
    print(f"lost by the loop (stage did not answer): {losses['unanswered_by_stage']}")
    print(
        f"recorder backlog (received - durable): max {report['recorder_backlog']['max']}, "
        f"last {report['recorder_backlog']['last']} over "
        f"{report['recorder_backlog']['samples']} diagnostics samples"
    )
    return report


def _print_progress(sampler: bench_ros_loop.ProcessSampler) -> None:
    rss = sampler.rss_kib()
    text = ", ".join(f"{name} {end / 1024:.1f}" for name, (_, end) in sorted(rss.items()) if end)
    print(f"  RSS MiB: {text}", flush=True)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    duration_s = args.minutes * 60.0
    out = args.out or Path(tempfile.mkdtemp(prefix="soak_")) / "runs"
    print(
        f"soak: {args.minutes:g} min realtime feedback run at 1 kHz, config {args.config}, "
        f"run under {out}",
        flush=True,
    )
    run = bench_ros_loop.run_loop(
        duration_s,
        out,
        sample_period_s=args.sample_period,
        on_sample=_print_progress,
        extra_args=("--config", str(args.config)),
    )
    out = run["bag"]
    figures = bench_ros_loop.loop_figures(run)
    report: dict[str, Any] = {"minutes": args.minutes, "loop": figures}
    report["rss_kib"] = {
        name: {"start": start, "end": end, "growth": (end - start) if start and end else None}
        for name, (start, end) in run["rss_kib"].items()
    }
    print(
        f"run ended {figures['final_state']} ({figures['reason']}), exit code {run['exit_code']}; "
        f"{figures['cycles']} cycles at {bench_ros_loop._fmt(figures['achieved_rate_hz'], 1)} Hz, "
        f"lost cycles {figures['lost_cycles']} "
        f"({bench_ros_loop._fmt(figures['lost_cycles_percent'], 3)} %), latency p50 "
        f"{bench_ros_loop._fmt(figures['latency_p50_us'])} us, p99 "
        f"{bench_ros_loop._fmt(figures['latency_p99_us'])} us"
    )
    print("RSS per node (KiB): start -> end (growth)")
    for name, values in sorted(report["rss_kib"].items()):
        print(f"  {name:20s} {values['start']} -> {values['end']} ({values['growth']:+d})")
    if out.is_dir():
        report.update(_bag_report(out))
    if args.json:
        args.json.write_text(json.dumps(report, indent=2, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
