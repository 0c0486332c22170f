"""The ``robotd`` command."""

from __future__ import annotations

import argparse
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
