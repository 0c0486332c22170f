"""The ``robotd`` command."""

from __future__ import annotations

import argparse
import json
import sys

from firmware_protocol.profiles import PROFILES

from . import __version__


def cmd_run(args: argparse.Namespace) -> int:
    print("robotd run: not yet — the perception-plan-act loop lands with the daemon issue (#5).")
    print("Meanwhile: `robotd stop-base --port DEV` and the drivers API (see README).")
    return 0


def cmd_stop_base(args: argparse.Namespace) -> int:
    """Open the port, send D,0,0, exit: the systemd ExecStopPost safety net."""
    from drivers import open_link
    from drivers.errors import LinkLost, RequestFailed
    from firmware_protocol import koala as kp
    from firmware_protocol.profiles import get_profile

    profile = get_profile(args.profile)
    options = {"timeout": args.timeout, "retries": args.retries}
    if args.baudrate:
        options["baudrate"] = args.baudrate
    # Not exclusive: if a dying robotd still holds the port, the stop must get through anyway.
    link = open_link(profile, args.port, exclusive=False, **options)
    try:
        link.open()
        link.request(kp.STOP)
    except (LinkLost, RequestFailed) as e:
        sent = link.send_blind(kp.STOP)
        print(f"robotd stop-base: {args.port}: no acknowledgement ({e}); "
              f"{'D,0,0 written blind' if sent else 'nothing could be written'}", file=sys.stderr)
        return 1
    finally:
        link.close()
    print(f"robotd stop-base: {args.port}: D,0,0 acknowledged")
    return 0


def cmd_experiment(args: argparse.Namespace) -> int:
    from . import experiments as ex

    if args.experiment == "table1":
        res = ex.table1(animats=args.animats, cycles=args.cycles, rt=args.rt, seed=args.seed,
                        workers=args.workers)
        print(ex.table1_json(res) if args.json else ex.format_table1(res))
        return 0
    if args.experiment == "goals":
        res = ex.goals(cycles=args.cycles, trials=args.trials, seed=args.seed, world=args.world)
        print(json.dumps(res, default=float) if args.json else ex.format_goals(res))
        return 0
    if args.experiment == "figures":
        for path in ex.figures(args.out, world=args.world, cycles=args.cycles, seed=args.seed):
            print(f"wrote {path}")
        return 0
    raise ValueError(f"unknown experiment {args.experiment!r}")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robotd", description="Onboard controller daemon for Koala / Labo3 robots.")
    p.add_argument("--version", action="version", version=f"robotd {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run the daemon (simulator backend by default)")
    run.set_defaults(func=cmd_run)

    sb = sub.add_parser("stop-base", help="send D,0,0 to a base and exit (for systemd ExecStopPost)")
    sb.add_argument("--port", required=True, help="device path, pyserial URL or can://IFACE/CH?tx=ID&rx=ID")
    sb.add_argument("--profile", default="koala", choices=sorted(PROFILES))
    sb.add_argument("--baudrate", type=int, default=None, help="override the profile's baud rate")
    sb.add_argument("--timeout", type=float, default=0.2, help="seconds to wait for the 'd' reply")
    sb.add_argument("--retries", type=int, default=2)
    sb.set_defaults(func=cmd_stop_base)

    exp = sub.add_parser("experiment", help="the paper's experiments on the simulator")
    exp_sub = exp.add_subparsers(dest="experiment", required=True)
    t1 = exp_sub.add_parser("table1", help="Table 1: place and transition cells in 1/2/4 rooms, beside the paper's")
    t1.add_argument("--animats", type=int, default=10)
    t1.add_argument("--cycles", type=int, default=50_000)
    t1.add_argument("--rt", type=float, default=0.97, help="recognition threshold")
    t1.add_argument("--seed", type=int, default=1)
    t1.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    t1.add_argument("--json", action="store_true")
    t1.set_defaults(func=cmd_experiment)
    go = exp_sub.add_parser("goals", help="goal reaching after exploration; soft vs strict competition")
    go.add_argument("--world", default="one-room")
    go.add_argument("--cycles", type=int, default=30_000, help="exploration cycles before the trials")
    go.add_argument("--trials", type=int, default=10, help="random starts per motivation")
    go.add_argument("--seed", type=int, default=1)
    go.add_argument("--json", action="store_true")
    go.set_defaults(func=cmd_experiment)
    fg = exp_sub.add_parser("figures", help="PNGs like the paper's Fig. 3, 5, 6 and 8")
    fg.add_argument("--out", required=True, help="directory to write into")
    fg.add_argument("--world", default="one-room")
    fg.add_argument("--cycles", type=int, default=20_000)
    fg.add_argument("--seed", type=int, default=1)
    fg.set_defaults(func=cmd_experiment)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:  # a bad option value: name it, no traceback
        print(f"robotd {args.command}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
