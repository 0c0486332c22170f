"""The ``robotd`` command."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import sys
import time
from dataclasses import replace

# One BLAS thread, set before numpy is first imported (robotd.config imports it, through the cycle): the model's
# matrix products are small (32 snapshots x 1,024 against a few hundred landmark neurons), and OpenBLAS's
# extra threads busy-wait against the loop, zenoh, the camera and the experiments' worker processes.
# Measured (bench/model.py's model step, 5,000 cells, two other jobs on the 2 cores): 48 ms -> 16.5 ms a step,
# perception 29 -> 11.6 ms; on the machine alone 5.51 -> 5.14 ms. An explicit setting in the environment wins;
# worker processes inherit it. (Set in main(), as it was until 2026-12-25, it came after numpy had loaded.)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from firmware_protocol.profiles import PROFILES  # noqa: E402

from . import __version__  # noqa: E402
from .config import BACKENDS, LANDMARK_MODES  # noqa: E402
from .errors import RobotdError, UsageError  # noqa: E402


def effective_config(args: argparse.Namespace):
    from . import config as C

    cfg = C.load(args.config)
    cfg = C.override(cfg, "robot", backend=args.backend, port=args.port, world=args.world, rate_hz=args.rate,
                     state_dir=args.state_dir, name=args.name, seed=args.seed)
    cfg = C.override(cfg, "camera", landmarks=args.landmarks)
    if args.zenoh_listen or args.zenoh_connect or args.zenoh_config:
        cfg = C.override(cfg, "zenoh", listen=tuple(args.zenoh_listen) if args.zenoh_listen else None,
                         connect=tuple(args.zenoh_connect) if args.zenoh_connect else None,
                         config_file=args.zenoh_config)
    return C.ros2_network(cfg)


def make_backend(cfg):
    from .backends import HardwareBackend, SimBackend

    r, b = cfg.robot, cfg.base
    if r.backend == "sim":
        from sim_backend.body import BodyNoise

        noise = BodyNoise(detect_probability=1.0 - cfg.camera.abstract_miss,
                          azimuth_noise_deg=cfg.camera.abstract_azimuth_noise_deg)
        return SimBackend(r.world, "koala", seed=r.seed, vision=cfg.camera.vision, deadman_s=b.deadman_s,
                          noise=noise, camera={"exposure_s": cfg.camera.exposure_ms / 1000.0})
    compass = camera = None
    if cfg.compass.port:
        from drivers.compass import Compass
        from firmware_protocol.profiles import SerialSettings

        compass = Compass(cfg.compass.port, cfg.compass.format, mode=cfg.compass.mode,
                          settings=SerialSettings(baudrate=cfg.compass.baudrate, stopbits=1))
    if cfg.camera.source:
        from drivers.camera import Camera

        camera = Camera(cfg.camera.source)
    return HardwareBackend(r.backend, r.port, deadman_s=b.deadman_s, timeout_s=b.timeout_s, retries=b.retries,
                           start_timeout_s=b.start_timeout_s,
                           baudrate=b.baudrate, compass=compass, camera=camera, vision=cfg.camera.vision)


def fitted(line: str, columns: int | None = None) -> str:
    """``line`` cut (or padded) to one terminal row: a line wider than the terminal wraps, and then every
    redraw with a carriage return scrolls instead of overwriting."""
    cols = shutil.get_terminal_size((200, 24)).columns if columns is None else columns
    width = max(20, cols - 1)
    return line[:width].ljust(width)


def status_line(state: dict) -> str:
    lp = state["loop"]
    mot = " ".join(f"{k}={v:.2f}" for k, v in state["motivations"].items())
    base = "ok" if state["base"]["ok"] else f"LOST ({state['base']['reason'][:30]})"
    faults = (" faults: " + ",".join(state["faults"])) if state["faults"] else ""
    return (f"cycle {state['cycle']:>6}  {state['mode']:<8} place {state['place']['id']:>4} "
            f"cells {state['place_cells']:>4} transitions {state['transitions']:>5}  {mot}  base {base}  "
            f"late {1e3 * lp['lateness']:5.1f} ms overruns {lp['overruns']}{faults}")


def _thresholds(text: str) -> list[float]:
    """An argparse type: one or more recognition thresholds in (0, 1), comma separated."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None
    if not values or not all(0 < v < 1 for v in values):
        raise argparse.ArgumentTypeError(f"{text}: a recognition threshold is in (0, 1)")
    return values


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _finite(text: str) -> float:
    """An argparse type: a finite number."""
    x = _number(text)
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text} is not a finite number")
    return x


def _angle(text: str) -> float:
    """An argparse type: degrees in (0, 180]."""
    x = _number(text)
    if not 0 < x <= 180:
        raise argparse.ArgumentTypeError(f"{text} must be an angle in (0, 180] degrees")
    return x


def _tcp_port(text: str) -> int:
    """An argparse type: a TCP port, 1-65535."""
    n = _at_least(1)(text)
    if n > 65535:
        raise argparse.ArgumentTypeError(f"{n} is not a TCP port (1-65535)")
    return n


def _positive(text: str) -> float:
    """An argparse type: a finite number > 0."""
    x = _number(text)
    if not (x > 0 and x < float("inf")):
        raise argparse.ArgumentTypeError(f"{text} must be a number of seconds > 0")
    return x


def _shard(text: str) -> tuple[int, int]:
    """--shard K/N: 1 <= K <= N."""
    try:
        k, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not K/N (e.g. 1/3)") from None
    if not 1 <= k <= n:
        raise argparse.ArgumentTypeError(f"{text!r}: K/N needs 1 <= K <= N")
    return k, n


def _check_writable_dir(path: str, what: str) -> None:
    """``path`` exists (or can be made) and a file can be written in it; else a UsageError naming ``what``."""
    import tempfile

    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".robotd-probe-"):
            pass
    except OSError as e:
        raise UsageError(f"{what}: {path} is not a writable directory ({e.strerror or e})") from None


@contextlib.contextmanager
def _records_lock(path: str, what: str):
    """Hold an exclusive lock on a ``--records`` file while a run writes it; a second run given the same file
    is refused up front (a UsageError naming it) instead of running the same missing animats or trials again and
    appending them twice (table1) or truncating the first run's file (goals). The lock is ``flock``'s, advisory
    and released by the kernel when the process ends however it ends, so a killed run leaves no stale lock."""
    import fcntl

    try:
        f = open(path, "a", encoding="utf-8")  # noqa: SIM115 (closed below; "a": the file's lines are kept)
    except OSError as e:  # (a directory of that name, a file not ours to write)
        raise UsageError(f"{what}: {path} cannot be written ({e.strerror or e})") from None
    try:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UsageError(f"{what}: {path} is being written by another run (it holds a lock on the file); "
                             "wait for it to end or give another file") from None
        yield
    finally:
        f.close()


def cmd_run(args: argparse.Namespace) -> int:
    import signal

    from .bus import Bus
    from .loop import Daemon
    from .sweep import changed_params

    cfg = effective_config(args)
    # Where the daemon writes is checked before anything starts: a map that cannot be saved would
    # otherwise be lost at shutdown, after a whole run.
    if cfg.robot.state_dir:
        _check_writable_dir(cfg.robot.state_dir, "--state-dir / [robot] state_dir")
    if args.record:
        _check_writable_dir(os.path.dirname(os.path.abspath(args.record)), f"--record {args.record}")
    bus = Bus(cfg.robot.name, cfg.zenoh)  # first: a taken port fails before a device or a file is touched
    metrics = None
    try:
        where = cfg.metrics.address()
        if where is not None:
            from .metrics import Metrics

            metrics = Metrics(where[0], where[1], name=cfg.robot.name)
            print(f"robotd {cfg.robot.name}: metrics on {metrics.start()}", flush=True)
        backend = make_backend(cfg)
        recorder = None
        if args.record:
            from .recorder import Recorder

            try:
                recorder = Recorder(args.record, config=cfg.as_dict(), seed=cfg.robot.seed)
            except OSError as e:
                raise UsageError(f"--record {args.record}: cannot write it ({e.strerror or e})") from None
    except BaseException:
        bus.close()
        if metrics is not None:
            metrics.close()
        raise
    daemon = Daemon(backend, name=cfg.robot.name, rate_hz=cfg.robot.rate_hz, state_dir=cfg.robot.state_dir,
                    save_every_s=cfg.robot.save_every_s, publish_every=cfg.zenoh.publish_every, seed=cfg.robot.seed,
                    recorder=recorder, joystick_timeout_s=cfg.robot.joystick_timeout_s,
                    params=cfg.model_params(), mirror=cfg.camera.mirror())
    bus.map_provider = daemon.map_json
    daemon.bus = bus
    daemon.metrics = metrics
    if cfg.ros2.enabled:
        from firmware_protocol.profiles import ir_angles_rad

        from .ros2 import IrRange, Ros2Node

        prof = backend.profile
        try:
            daemon.ros2 = Ros2Node(bus.session, cfg.ros2, ir_angles_deg=[math.degrees(a) for a in ir_angles_rad(prof)],
                                   ir_range_m=IrRange(prof.ir_max, cfg.ros2.ir_half_range_m),
                                   wheel_base_m=daemon.kernel.agent.body.wheel_base_m,
                                   on_command=lambda cmd: bus.commands.put((cmd, {"ok": True, "from": "ros2"})))
        except BaseException:
            bus.close()
            raise
        if recorder is not None:
            daemon.ros2.tap = recorder.ros2  # the ROS 2 messages beside the JSON channels
        ns = cfg.ros2.namespace or "/"
        print(f"robotd {cfg.robot.name}: ROS 2 ({cfg.ros2.distro}, domain {cfg.ros2.domain_id}, namespace {ns}): "
              f"odom, tf, ir/range_<i>; cmd_vel; zenoh connect {', '.join(cfg.zenoh.connect)}", flush=True)
    signal.signal(signal.SIGTERM, daemon.request_stop)
    signal.signal(signal.SIGINT, daemon.request_stop)
    live = args.status or (args.status is None and sys.stdout.isatty())
    if live:
        import logging

        # the live line says how it goes; only warnings and errors interrupt it (the journal gets everything)
        logging.getLogger("robotd").setLevel(logging.WARNING)
        last = [0.0]

        def show(state: dict) -> None:
            now = time.monotonic()
            if now - last[0] >= 0.5:
                last[0] = now
                print("\r" + fitted(status_line(state)), end="", flush=True)

        daemon.on_cycle = show
    try:
        what = daemon.start()
        print(f"robotd {cfg.robot.name}: {what} ({daemon.kernel.landmarks} landmarks); "
              f"zenoh {', '.join(cfg.zenoh.listen)}; "
              f"keys robot/{cfg.robot.name}/{{state,cmd,map,events,camera,model}}", flush=True)
        changed = changed_params(cfg.model_params())  # (from [model], [compass] or [camera]: what runs)
        if changed:
            print(f"robotd {cfg.robot.name}: model parameters other than the defaults: "
                  + ", ".join(f"{k} = {v}" for k, v in changed.items()), flush=True)
        stats = daemon.run(duration_s=args.duration)
    finally:
        bus.close()
        if metrics is not None:
            metrics.close()
    if live:
        print()
    print(f"robotd {cfg.robot.name}: stopped after {stats.cycles} cycles, {stats.overruns} overruns; "
          f"{daemon.agent.summary()['place_cells']} place cells", flush=True)
    if daemon.save_failures:  # the last save failed: say what was lost, and fail (systemd shows it)
        print(f"robotd run: the learned map could not be saved to {daemon.model_path} "
              f"({daemon.save_failures} attempts; see the model_save_failed events)", file=sys.stderr)
        return 1
    return 0


def cmd_send(args: argparse.Namespace) -> int:
    import zenoh

    from .bus import client_config

    if args.all:
        return _send_all(args)
    with zenoh.open(client_config(args.connect)) as session:
        end = time.monotonic() + args.timeout
        replies: list = []
        while not replies and time.monotonic() < end:  # (a route through a hub may take a moment to come)
            replies = list(session.get(f"robot/{args.name}/{args.key}", payload=args.json,
                                       timeout=max(0.1, min(1.0, end - time.monotonic()))))
    if not replies:
        print(f"robotd send: no answer from robot/{args.name}/{args.key} on {', '.join(args.connect)}",
              file=sys.stderr)
        return 1
    r = replies[0]
    if r.ok is not None:
        print(r.ok.payload.to_string())
        return 0
    print(r.err.payload.to_string() if r.err is not None else "robotd send: an empty reply", file=sys.stderr)
    return 1


def _send_all(args: argparse.Namespace) -> int:
    """``send --all``: the command to every robot on the network, one line per answer. The robots are those
    whose liveliness token ``robot/<name>`` is there; one query ``robot/*/<key>`` first, then each robot that
    has not answered yet on its own key until ``--timeout`` (measured: a fleet query through the hub right
    after the session opened sometimes reached no one), so none is sent a command twice."""
    import json as _json

    import zenoh

    from .bus import client_config

    answers: dict[str, tuple[bool, str]] = {}
    end = time.monotonic() + args.timeout

    def ask(key: str) -> None:
        left = max(0.1, min(1.0, end - time.monotonic()))
        for r in session.get(key, payload=args.json, timeout=left, target=zenoh.QueryTarget.ALL,
                             consolidation=zenoh.ConsolidationMode.NONE):  # each answer as it arrives
            if r.ok is not None:
                answers[str(r.ok.key_expr).split("/")[1]] = (True, r.ok.payload.to_string())
            elif r.err is not None and key != f"robot/*/{args.key}":
                answers[key.split("/")[1]] = (False, r.err.payload.to_string())
            elif r.err is not None:
                answers[f"(unnamed {len(answers)})"] = (False, r.err.payload.to_string())

    with zenoh.open(client_config(args.connect)) as session:
        # The robots: their tokens, as they arrive (a session just opened through a hub learns its routes over a
        # few hundred ms: measured, a liveliness get right after opening listed one robot of two), until no new
        # one came for half a second.
        robots: set[str] = set()
        seen = [time.monotonic()]

        def on_token(sample) -> None:
            if sample.kind != zenoh.SampleKind.DELETE:
                robots.add(str(sample.key_expr).split("/")[1])
                seen[0] = time.monotonic()

        tokens = session.liveliness().declare_subscriber("robot/*", on_token, history=True)
        settle_end = time.monotonic() + min(2.0, args.timeout / 2)
        while time.monotonic() < settle_end and time.monotonic() - seen[0] < 0.5:
            time.sleep(0.05)
        tokens.undeclare()
        ask(f"robot/*/{args.key}")
        while time.monotonic() < end and robots - set(answers):
            for name in sorted(robots - set(answers)):
                ask(f"robot/{name}/{args.key}")
    missing = sorted(robots - set(answers))
    if not answers:
        print(f"robotd send --all: no robot answered robot/*/{args.key} on {', '.join(args.connect)}",
              file=sys.stderr)
        return 1
    for name in sorted(answers):
        ok, text = answers[name]
        print(_json.dumps({"robot": name, "ok": ok, "reply": _json.loads(text) if text else None}))
    for name in missing:
        print(f"robotd send --all: {name} is on the network but did not answer within {args.timeout:g} s",
              file=sys.stderr)
    return 0 if not missing and all(ok for ok, _ in answers.values()) else 1


def cmd_hub(args: argparse.Namespace) -> int:
    """A zenoh router for a fleet (``robotd hub``), until SIGINT or SIGTERM."""
    import zenoh

    from . import config as C
    from .bus import _zenoh_reason
    from .fleet import hub_config

    cfg = C.load(args.config)
    zc = cfg.zenoh if not args.listen else replace(cfg.zenoh, listen=tuple(args.listen))
    try:
        session = zenoh.open(hub_config(zc))
    except zenoh.ZError as e:
        print(f"robotd hub: cannot listen on {', '.join(zc.listen)}: {_zenoh_reason(e)}", file=sys.stderr)
        return 1
    print(f"robotd hub: zenoh router {session.info.zid()} listening on {', '.join(zc.listen)}; robots connect "
          f"with [zenoh] connect = {list(zc.listen)}", flush=True)
    return _serve(args.duration, session.close)


def _serve(duration: float | None, close) -> int:
    """Until SIGINT or SIGTERM (or ``duration`` seconds), then ``close()``: the hub's and the bridge's life."""
    import signal
    import threading

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        stop.wait(duration if duration else None)
    finally:
        close()
    return 0


def cmd_fleet(args: argparse.Namespace) -> int:
    """Every robot on the network, live (or once with ``--json``)."""
    import json as _json

    import zenoh

    from .bus import client_config
    from .fleet import FleetView, format_fleet

    with zenoh.open(client_config(args.connect)) as session:
        view = FleetView(session)
        try:
            if args.json:
                time.sleep(args.wait)  # the tokens' history and a state or two arrive
                print(_json.dumps({"robots": view.robots()}))
                return 0
            end = time.monotonic() + (args.duration if args.duration else 1e18)
            while time.monotonic() < end:
                print("\x1b[2J\x1b[H" + format_fleet(view.robots()), flush=True)
                time.sleep(0.5)
        finally:
            view.close()
    return 0


def cmd_map_show(args: argparse.Namespace) -> int:
    """Draw the learned cognitive map: of a saved model (``--state-dir`` / ``--model``) or of a live robot."""
    from . import mapview
    from .model.persistence import ModelFileError
    from .plot import write_png

    if args.model or args.state_dir:
        path = args.model or os.path.join(args.state_dir, "model.npz")
        try:
            m = mapview.from_model_file(path)
        except ModelFileError as e:
            print(f"robotd map show: {e}", file=sys.stderr)
            return 1
        where = path
    else:
        import zenoh

        from .bus import client_config

        key = f"robot/{args.name}/map"
        with zenoh.open(client_config(args.connect)) as session:
            replies = [r.ok for r in session.get(key, timeout=args.timeout) if r.ok is not None]
        if not replies:
            print(f"robotd map show: no answer from {key} on {', '.join(args.connect)}",
                  file=sys.stderr)
            return 1
        try:
            m = mapview.parse_map(replies[0].payload.to_string())
        except ValueError as e:
            print(f"robotd map show: {key} answered what is not a map robotd can draw: {e}", file=sys.stderr)
            return 1
        where = key
    walls = None
    if args.world:
        if not args.truth:
            print("robotd map show: --world draws the simulated world's walls, in the true frame: add --truth",
                  file=sys.stderr)
            return 2
        from sim_backend.world import World

        walls = World.load(args.world).segments
    try:
        image = mapview.draw(m, truth=args.truth, walls=walls)
    except ValueError as e:
        print(f"robotd map show: {e}", file=sys.stderr)
        return 1
    try:
        write_png(args.out, image)
    except OSError as e:
        print(f"robotd map show: --out {args.out}: {e}", file=sys.stderr)
        return 1
    print(f"robotd map show: {m['place_cells']} places, {len(m['transitions'])} transitions from {where} -> {args.out}")
    return 0


def cmd_foxglove(args: argparse.Namespace) -> int:
    """Serve a robot to Foxglove / Lichtblick (the Foxglove WebSocket protocol) until SIGINT or SIGTERM."""
    import zenoh

    from .bus import client_config
    from .foxglove_bridge import FoxgloveBridge, layout

    if args.write_layout:
        try:
            with open(args.write_layout, "w") as f:
                f.write(json.dumps(json.loads(layout()), indent=1) + "\n")
        except OSError as e:
            print(f"robotd foxglove: --write-layout {args.write_layout}: {e.strerror}", file=sys.stderr)
            return 1
        print(f"robotd foxglove: layout -> {args.write_layout} (Foxglove: Layouts, Import from file)")
        return 0
    tls: list[bytes | None] = []
    for flag, path in (("--tls-cert", args.tls_cert), ("--tls-key", args.tls_key)):
        if path is None:
            tls.append(None)
            continue
        try:
            with open(path, "rb") as f:
                tls.append(f.read())
        except OSError as e:
            print(f"robotd foxglove: {flag} {path}: {e.strerror}", file=sys.stderr)
            return 2
    if (tls[0] is None) != (tls[1] is None):
        print("robotd foxglove: --tls-cert and --tls-key go together", file=sys.stderr)
        return 2
    with zenoh.open(client_config(args.connect)) as session:
        try:
            bridge = FoxgloveBridge(session, name=args.name, host=args.host, port=args.port, tls_cert=tls[0],
                                    tls_key=tls[1])
        except RuntimeError as e:  # the SDK's own errors (a port in use) are RuntimeErrors
            print(f"robotd foxglove: could not serve on {args.host}:{args.port}: {e}", file=sys.stderr)
            return 1
        scheme = "wss" if tls[0] else "ws"
        print(f"robotd foxglove: serving {args.name or 'the first robot seen'} from {', '.join(args.connect)} "
              f"on {scheme}://{args.host}:{bridge.port} (open it in Foxglove: Open connection, "
              f"Foxglove WebSocket; layout: foxglove/robotd-layout.json)", flush=True)
        return _serve(args.duration, bridge.close)


STALE_S = 1.0  # watch marks a state older than this as stale


def cmd_watch(args: argparse.Namespace) -> int:
    import json as _json

    import zenoh

    from .bus import client_config

    seen: dict = {"n": 0, "at": 0.0, "view": "", "stale": False}

    def on_state(sample) -> None:
        seen["n"] += 1
        seen["at"], seen["stale"] = time.monotonic(), False
        st = _json.loads(sample.payload.to_string())
        view = (f"{st['name']}  cycle {st['cycle']}  mode {st['mode']}  goal {st['goal']}\n"
                f"  pose x={st['pose']['x']:.2f} y={st['pose']['y']:.2f} theta={st['pose']['theta']:.2f}  "
                f"heading {st['heading_deg']}  wheels {st['wheels']}\n"
                f"  place {st['place']['id']} ({st['place']['activity']:.3f})  place cells {st['place_cells']}  "
                f"transitions {st['transitions']}  links {st['links']}\n"
                f"  motivations {st['motivations']}\n"
                f"  base {'ok' if st['base']['ok'] else 'LOST: ' + st['base']['reason']}  faults {st['faults']}\n"
                f"  loop lateness {1e3 * st['loop']['lateness']:.2f} ms  overruns {st['loop']['overruns']}  "
                f"stages {st['loop']['stage_ms']}")
        diag = st.get("diagnostics") or {}
        bad = [f"{k} {v['level']} ({v['message']})" for k, v in diag.items() if v["level"] != "OK"]
        view += "\n  health: " + ("; ".join(bad) if bad else f"all OK ({', '.join(diag)})" if diag else "-")
        seen["view"] = view
        if args.once:
            print(view, flush=True)
        else:
            print("\x1b[2J\x1b[H" + view, flush=True)

    if args.field_out:
        return _field_picture(args)
    with zenoh.open(client_config(args.connect)) as session:
        session.declare_subscriber(f"robot/{args.name}/state", on_state)
        start = time.monotonic()
        end = start + (args.duration if args.duration else 1e18)
        while time.monotonic() < end and not (args.once and seen["n"]):
            now = time.monotonic()
            if args.once and now - start > args.timeout:
                break
            if not args.once and seen["n"] and not seen["stale"] and now - seen["at"] > STALE_S:
                # a robot that stopped publishing is not shown as if it were live
                seen["stale"] = True
                print("\x1b[2J\x1b[H" + seen["view"] + f"\n  STALE: no state for more than {STALE_S:g} s "
                      "(robot stopped or unreachable)", flush=True)
            time.sleep(0.05)
    if args.once and not seen["n"]:
        print(f"robotd watch: no state from robot/{args.name} on {', '.join(args.connect)} within "
              f"{args.timeout:g} s (is it running? is --connect its endpoint?)", file=sys.stderr)
        return 1
    return 0


def _field_picture(args: argparse.Namespace) -> int:
    """``watch --field-out``: the next ``robot/<name>/model`` message as a picture of the neural field."""
    import json as _json
    import threading

    import zenoh

    from .bus import client_config
    from .mapview import draw_field
    from .plot import write_png

    got: list[dict] = []
    done = threading.Event()

    def on_model(sample) -> None:
        if not got:
            got.append(_json.loads(sample.payload.to_string()))
            done.set()

    with zenoh.open(client_config(args.connect)) as session:
        session.declare_subscriber(f"robot/{args.name}/model", on_model)
        done.wait(args.timeout)
    if not got:
        print(f"robotd watch: no model view from robot/{args.name}/model on {', '.join(args.connect)} within "
              f"{args.timeout:g} s", file=sys.stderr)
        return 1
    try:
        write_png(args.field_out, draw_field(got[0]))
    except OSError as e:
        print(f"robotd watch: --field-out {args.field_out}: {e}", file=sys.stderr)
        return 1
    print(f"robotd watch: the neural field of robot/{args.name} at cycle {got[0]['cycle']} -> {args.field_out}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from .recorder import Divergence, replay

    try:
        res = replay(args.file, progress=lambda n: print(f"  {n} cycles", file=sys.stderr, flush=True))
    except Divergence as e:
        print(f"robotd replay: {args.file}: diverged at {e}", file=sys.stderr)
        return 1
    same = ("identical" if res["max_wheel_difference"] == 0.0 else
            f"the same to {res['max_wheel_difference']:.1g} m/s (another numpy, OpenCV or CPU rounds the last bits)")
    print(f"robotd replay: {args.file}: {res['cycles']} cycles, wheel commands {same}; "
          f"{res['summary']['place_cells']} place cells, {res['summary']['transitions']} transitions")
    return 0


def cmd_log_recover(args: argparse.Namespace) -> int:
    from .recorder import recover

    c = recover(args.input, args.output)
    print(f"robotd log recover: {args.output}: {c['messages']} messages on {c['channels']} channels, "
          f"{c['metadata']} metadata, {c['attachments']} attachments"
          + (" (the unfinished last chunk was dropped)" if c["truncated"] else ""))
    return 0


def cmd_config_check(args: argparse.Namespace) -> int:
    from . import config as C

    cfg = C.ros2_network(C.load(args.file))  # the effective configuration, as `run` uses it
    if cfg.robot.backend == "sim":  # what `run` would load: a world that does not exist fails here too
        from sim_backend.world import World

        World.load(cfg.robot.world)
    print(cfg.to_json())
    return 0


def cmd_photos(args: argparse.Namespace) -> int:
    """A photograph check on the user's own images (robotd/photo_check.py)."""
    from . import config as C
    from . import photo_check as P

    cfg = C.load(args.config)
    photos = P.read_manifest(args.manifest)
    base = os.path.dirname(os.path.abspath(args.manifest))
    images = [P.read_image(p, base) for p in photos]
    from .sweep import with_params

    # the model as configured, less the camera's exposure (a photograph is a still)
    params = cfg.compass.model_params(with_params(cfg.model))
    res = P.check(photos, images, params=params, mirror=cfg.camera.mirror(), frames=args.frames, orb=not args.no_orb,
                  equirect=args.equirect, mirrored=args.mirrored)
    res["manifest"] = args.manifest
    if args.out:
        if not args.out.lower().endswith(".png"):
            raise UsageError(f"--out {args.out}: the plan is written as PNG: give a name ending in .png")
        try:
            res["figure"] = P.draw_check(res, args.out, title=f"robotd photos: {os.path.basename(args.manifest)}")
        except OSError as e:
            raise UsageError(f"--out {args.out}: {e}") from None
    print(json.dumps(res) if args.json else P.format_check(res, verbose=args.verbose))
    return 0


def cmd_calibrate_mirror(args: argparse.Namespace) -> int:
    """Frames from the camera while the robot moves -> the [camera] mirror_* keys (robotd/mirror_fit.py)."""
    from drivers.camera import Camera, parse_source

    from .mirror_fit import MirrorFitError, as_toml, fit_mirror

    if not args.every_s >= 0 or not args.timeout > 0:
        raise UsageError(f"--every-s {args.every_s:g} --timeout {args.timeout:g}: need every-s >= 0 and timeout > 0")
    try:
        source = parse_source(args.source)
    except ValueError as e:
        raise UsageError(f"--source: {e}") from None
    frames: list = []
    seq = 0
    deadline = time.monotonic() + args.timeout
    with Camera(source, pace_file=False) as cam:
        while len(frames) < args.frames and time.monotonic() < deadline:
            f = cam.wait_frame(seq, timeout=0.5)
            if f is None:
                if cam.status().state == "ended":
                    break
                continue
            seq = f.seq
            frames.append(f.image)
            if args.every_s > 0:
                time.sleep(args.every_s)
        status = cam.status()
    if not frames:
        raise UsageError(f"--source {args.source}: no frame in {args.timeout:g} s (camera {status.state}: "
                         f"{status.reason or 'no reason given'})")
    try:
        fit = fit_mirror(frames)
    except MirrorFitError as e:
        raise UsageError(f"--source {args.source}: {e}") from None
    print(f"# {fit.frames} frames; the rim's outline within {fit.outer_rms_px:.1f} px (rms) of the circle, the "
          f"centre's within {fit.inner_rms_px:.1f} px")
    print(as_toml(fit), end="")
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


def _report(args: argparse.Namespace, res: dict, fmt, draw) -> int:
    """An experiment's result: its figure when ``--out`` is given, then JSON (``--json``) or its table."""
    if args.out:
        draw(res, args.out)
    print(json.dumps(res) if args.json else fmt(res))
    if args.out and not args.json:
        print(f"wrote {args.out}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from . import sweep as S

    if args.noise and args.experiment != "recognition":
        raise UsageError(f"--noise: only the recognition experiment takes degraded sensing, not {args.experiment}")
    if args.noise:
        from .recognition import Perturbation

        Perturbation.parse(args.noise).check_mode(args.landmarks)  # refused before any job starts
    params = [S.parse_param(p) for p in args.param]
    S.check_params(params, args.landmarks)
    worlds = [w.strip() for w in args.worlds.split(",") if w.strip()]
    from sim_backend.world import World

    for w in worlds:
        World.load(w)  # an unknown world is refused before any job starts
    _check_writable_dir(args.out, f"--out {args.out}")
    jobs = S.jobs(args.experiment, worlds, params, args.seeds, landmarks=args.landmarks, cycles=args.cycles,
                  animats=args.animats, trials=args.trials, noise=args.noise or "")
    results = S.sweep(jobs, args.out, S.executor(args.executor, args.workers),
                      log=lambda m: print(m, file=sys.stderr, flush=True))
    rows = S.summarise({j.name: results[j.name] for j in jobs})
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(rows, f, indent=1)
    print(json.dumps(rows) if args.json else S.format_summary(rows))
    return 0


def _model_options(given: list[str], landmarks: str):
    """The model's parameters with ``--param SECTION.FIELD=VALUE``s (one value each), refused by name before
    a long run."""
    from . import sweep as S

    params = [S.parse_param(p) for p in given]
    for key, values in params:
        if len(values) != 1:
            raise UsageError(f"--param {key}: one value here (a sweep takes several: robotd experiment sweep)")
    S.check_params(params, landmarks)
    return S.with_params({k: v[0] for k, v in params})


def cmd_experiment(args: argparse.Namespace) -> int:
    from . import experiments as ex

    out = getattr(args, "out", None)
    if out and args.experiment == "figures":
        _check_writable_dir(out, f"--out {out}")
    elif out:  # a figure file: refused before a long run, not after it
        if os.path.splitext(out)[1].lower() != ".png":
            raise UsageError(f"--out {out}: the figure is written as PNG: give a name ending in .png")
        _check_writable_dir(os.path.dirname(os.path.abspath(out)), f"--out {out}")

    if args.experiment == "table1":
        if args.out and not args.curve:
            raise UsageError("table1: --out draws the convergence curve: add --curve")
        if args.curve and args.curve_every > args.cycles:
            raise UsageError(f"table1: --curve-every {args.curve_every} is more than --cycles {args.cycles}: "
                             "the curve would have no point")
        every = args.curve_every if args.curve else 0
        from .sweep import parse_param

        if any(parse_param(p)[0] == "place.rt" for p in args.param):
            raise UsageError("table1: --param place.rt: the threshold is --rt (several: --rt 0.95,0.97,0.98)")
        mp = _model_options(args.param, args.landmarks)
        if args.shard is not None:  # (refused before a long run, not after it, as the rest)
            if not args.records:
                raise UsageError("table1: --shard K/N writes the shard's animats for table1-pool: add --records")
            if args.shard[1] > 3 * args.animats:
                raise UsageError(f"table1: --shard {args.shard[0]}/{args.shard[1]}: more shards than the "
                                 f"{3 * args.animats} animats (--animats {args.animats} in each of 3 worlds)")
        if args.records:  # refused before a long run, not after it
            if len(args.rt) > 1:
                raise UsageError("table1: --records keeps one table: give one --rt")
            _check_writable_dir(os.path.dirname(os.path.abspath(args.records)), f"--records {args.records}")
        try:
            with _records_lock(args.records, "table1 --records") if args.records else contextlib.nullcontext():
                results = [ex.table1(animats=args.animats, cycles=args.cycles, rt=rt, seed=args.seed,
                                     workers=args.workers, run=ex.ExplorationRun(landmarks=args.landmarks),
                                     curve_every=every, params=mp, records=args.records, shard=args.shard)
                           for rt in args.rt]
        except ValueError as e:
            if not args.records or not str(e).startswith(args.records):
                raise
            raise UsageError(f"table1 --records: {e}") from None
        if args.out:
            base, ext = os.path.splitext(args.out)
            for r in results:
                ex.draw_table1_curve(r, args.out if len(results) == 1 else f"{base}_rt{r['rt']}{ext}")
        if args.json:
            print(ex.table1_json(results[0] if len(results) == 1 else {"rt_sweep": results}))
        else:
            print("\n\n".join(ex.format_table1(r) for r in results))
        return 0
    if args.experiment == "goals":
        if args.records:  # refused before a long run, not after it
            _check_writable_dir(os.path.dirname(os.path.abspath(args.records)), f"--records {args.records}")
        with _records_lock(args.records, "goals --records") if args.records else contextlib.nullcontext():
            res = ex.goals(cycles=args.cycles, trials=args.trials, seed=args.seed, world=args.world,
                           landmarks=args.landmarks, seeds=args.seeds, timeout=args.timeout, workers=args.workers,
                           records=args.records, params=_model_options(args.param, args.landmarks))
        print(json.dumps(res, default=float) if args.json else ex.format_goals(res))
        return 0
    if args.experiment == "goals-pool":
        try:
            from .goal_records import pool_goal_records

            res = pool_goal_records(args.files)
        except ValueError as e:
            raise UsageError(f"goals-pool: {e}") from None
        print(json.dumps(res, default=float) if args.json else ex.format_goals(res))
        return 0
    if args.experiment == "table1-pool":
        try:
            res = ex.pool_table1_records(args.files)
        except ValueError as e:
            raise UsageError(f"table1-pool: {e}") from None
        if args.out:
            if not any(r.get("curve") for r in res["worlds"].values()):
                raise UsageError("table1-pool --out: these records hold no curve (their run had no --curve)")
            ex.draw_table1_curve(res, args.out)
        print(ex.table1_json(res) if args.json else ex.format_table1(res))
        return 0
    if args.experiment == "figures":
        print(f"figures of {args.world} ({args.landmarks} landmarks), {args.cycles} exploration cycles, "
              f"seed {args.seed}")
        for path in ex.figures(args.out, world=args.world, cycles=args.cycles, seed=args.seed,
                               landmarks=args.landmarks):
            print(f"wrote {path}")
        return 0
    if args.experiment == "recognition":
        from . import recognition as R

        noise = R.Perturbation.parse(args.noise)
        noise.check_mode(args.landmarks)
        res = R.recognition(world=args.world, landmarks=args.landmarks, cycles=args.cycles, seed=args.seed,
                            noise=noise, poses=args.poses, params=_model_options(args.param, args.landmarks),
                            progress=lambda c, n: print(f"  {c}/{args.cycles} cycles: {n} place cells",
                                                        file=sys.stderr, flush=True))
        print(json.dumps(res, default=float) if args.json else R.format_recognition(res))
        return 0
    if args.experiment == "field":
        from . import field_sweep as F

        res = F.field_sweep(sweep=F.Sweep(max_separation_deg=args.max, step_deg=args.step))
        return _report(args, res, F.format_field_sweep, F.draw_field_sweep)
    if args.experiment == "placefield":
        from . import place_field as PF

        res = PF.place_field(world=args.world, landmarks=args.landmarks, cycles=args.cycles, seed=args.seed,
                             spots=args.spots)
        return _report(args, res, PF.format_place_field, PF.draw_place_field)
    if args.experiment == "joystick":
        from . import joystick_run as J

        try:
            start = tuple(float(v) for v in args.start.split(","))
        except ValueError:
            start = ()
        if len(start) != 2 or not all(math.isfinite(v) for v in start):
            raise UsageError(f"--start {args.start!r}: expected X,Y in metres")
        res = J.joystick_run(world=args.world, start=(start[0], start[1]), heading_deg=args.heading,
                             cycles=args.cycles, seed=args.seed)
        return _report(args, res, J.format_joystick_run, J.draw_joystick_run)
    if args.experiment == "latent":
        from . import latent as LL

        res = LL.latent_learning(world=args.world, cycles=args.cycles, trials=args.trials, seed=args.seed,
                                 timeout=args.timeout, landmarks=args.landmarks)
        print(json.dumps(res) if args.json else LL.format_latent(res))
        return 0
    if args.experiment == "links":
        from . import links as LK

        res = LK.link_effect(world=args.world, cycles=args.cycles, trials=args.trials, seed=args.seed,
                             timeout=args.timeout, landmarks=args.landmarks)
        print(json.dumps(res) if args.json else LK.format_link_effect(res))
        return 0
    raise AssertionError(f"argparse let through experiment {args.experiment!r}")


def cmd_messages(args: argparse.Namespace) -> int:
    from . import messages as M

    if args.schema:
        if args.schema not in M.MESSAGES:
            raise UsageError(f"no message {args.schema!r}; known: {sorted(M.MESSAGES)}")
        print(json.dumps(M.json_schema(M.MESSAGES[args.schema], args.schema), indent=2))
    else:
        print(M.markdown())
    return 0


def _at_least(lo: int):
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if n < lo:
            raise argparse.ArgumentTypeError(f"{n} is less than {lo}")
        return n

    return parse


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robotd", description="Onboard controller daemon for Koala / Labo3 robots.")
    p.add_argument("--version", action="version", version=f"robotd {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run the daemon (simulator backend by default)")
    run.add_argument("--config", default=None, help="TOML file (e.g. /etc/robotd/robotd.toml)")
    run.add_argument("--log-format", choices=("auto", "text", "json", "journal"), default="auto",
                     help="stderr log lines: auto = journal priority prefixes under systemd, text otherwise; "
                          "json = one object a line")
    run.add_argument("--backend", default=None, choices=list(BACKENDS))
    run.add_argument("--port", default=None, help="the base's serial device or URL")
    run.add_argument("--world", default=None, help="sim backend: preset or world file")
    run.add_argument("--landmarks", default=None, choices=list(LANDMARK_MODES),
                     help="vision (default: camera images, the paper's system) or abstract (simulator only: "
                          "exact landmark ids, a fast experimental mode)")
    run.add_argument("--rate", type=float, default=None, help="loop rate in Hz (default 20)")
    run.add_argument("--duration", type=_positive, default=None, help="stop after this many seconds")
    run.add_argument("--state-dir", default=None, help="where the learned map is loaded and saved")
    run.add_argument("--name", default=None, help="robot name: zenoh keys robot/NAME/...")
    run.add_argument("--seed", type=_at_least(0), default=None)
    run.add_argument("--zenoh-listen", action="append", default=[], metavar="ENDPOINT")
    run.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT")
    run.add_argument("--zenoh-config", default=None, help="a zenoh JSON5 config file")
    run.add_argument("--record", default=None, metavar="FILE.mcap", help="record everything to an MCAP file")
    run.add_argument("--status", action=argparse.BooleanOptionalAction, default=None,
                     help="live status line (default: when stdout is a terminal)")
    run.set_defaults(func=cmd_run)

    for verb, helptext in (("watch", "a live view of a robot's state"), ("send", "send a JSON command")):
        sp = sub.add_parser(verb, help=helptext)
        sp.add_argument("--name", default="robot")
        sp.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                        help="zenoh endpoint of the robot (default tcp/127.0.0.1:7447)")
        if verb == "send":
            sp.add_argument("json", help='e.g. \'{"mode": "stop"}\'')
            sp.add_argument("--all", action="store_true", help="every robot on the network (robot/*): a fleet stop")
            sp.add_argument("--key", default="cmd", choices=["cmd", "map"])
            sp.add_argument("--timeout", type=_positive, default=3.0)
            sp.set_defaults(func=cmd_send)
        else:
            sp.add_argument("--once", action="store_true", help="print one state and exit")
            sp.add_argument("--timeout", type=_positive, default=5.0,
                            help="with --once: give up after this many seconds without a state")
            sp.add_argument("--duration", type=_positive, default=None)
            sp.add_argument("--field-out", default=None, metavar="FILE.png",
                            help="draw the robot's neural field (robot/<name>/model) once to a PNG and exit")
            sp.set_defaults(func=cmd_watch)

    fx = sub.add_parser("foxglove", help="serve a live robot to Foxglove / Lichtblick (WebSocket; the "
                                         "'foxglove' extra)")
    fx.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                    help="zenoh endpoint of the robot (default tcp/127.0.0.1:7447)")
    fx.add_argument("--name", default=None, help="the robot to bridge (default: the first whose state arrives)")
    fx.add_argument("--host", default="127.0.0.1", help="address to serve on (default loopback only)")
    fx.add_argument("--port", type=_tcp_port, default=8765)
    fx.add_argument("--tls-cert", default=None, metavar="PEM", help="serve wss:// with this certificate ...")
    fx.add_argument("--tls-key", default=None, metavar="PEM", help="... and this private key")
    fx.add_argument("--duration", type=_positive, default=None, help="stop after this many seconds")
    fx.add_argument("--write-layout", default=None, metavar="FILE.json",
                    help="write the Foxglove layout of these channels (foxglove/robotd-layout.json) and exit")
    fx.set_defaults(func=cmd_foxglove)

    hb = sub.add_parser("hub", help="a zenoh router for a fleet of robots (without a zenohd binary)")
    hb.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                    help="where robots connect (default: [zenoh] listen of --config, tcp/127.0.0.1:7447)")
    hb.add_argument("--config", default=None, help="a robotd TOML file: its [zenoh] table ([zenoh.extra]: auth, "
                                                   "TLS, access_control)")
    hb.add_argument("--duration", type=_positive, default=None, help="stop after this many seconds")
    hb.set_defaults(func=cmd_hub)

    fl = sub.add_parser("fleet", help="every robot on the network: mode, places, base, loop rate, age")
    fl.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                    help="zenoh endpoint of the hub or a robot (default tcp/127.0.0.1:7447)")
    fl.add_argument("--json", action="store_true", help="print the list once, as JSON, and exit")
    fl.add_argument("--wait", type=_positive, default=1.0, help="with --json: seconds to listen first")
    fl.add_argument("--duration", type=_positive, default=None)
    fl.set_defaults(func=cmd_fleet)

    rp = sub.add_parser("replay", help="run the model on a recording; exit 1 at the first divergent cycle")
    rp.add_argument("file")
    rp.set_defaults(func=cmd_replay)
    logp = sub.add_parser("log", help="recording tools")
    log_sub = logp.add_subparsers(dest="log_command", required=True)
    rec = log_sub.add_parser("recover", help="rebuild a readable file from a recording cut short")
    rec.add_argument("input")
    rec.add_argument("output")
    rec.set_defaults(func=cmd_log_recover)

    cfgp = sub.add_parser("config", help="configuration tools")
    cfg_sub = cfgp.add_subparsers(dest="config_command", required=True)
    chk = cfg_sub.add_parser("check", help="validate a TOML config and print the effective configuration")
    chk.add_argument("file")
    chk.set_defaults(func=cmd_config_check)

    cm = sub.add_parser("calibrate-mirror", help="where the mirror sits in the camera's frames: prints the [camera] "
                                                 "mirror_* keys (take the frames while the robot moves)")
    cm.add_argument("--source", required=True, help="the camera: an index, a path or a URL (as [camera] source)")
    cm.add_argument("--frames", type=_at_least(1), default=30, help="frames to average (the inner radius needs ~20)")
    cm.add_argument("--every-s", type=float, default=0.2, help="seconds between frames taken")
    cm.add_argument("--timeout", type=float, default=30.0, help="give up after this many seconds")
    cm.set_defaults(func=cmd_calibrate_mirror)
    ph = sub.add_parser("photos", help="place recognition on your own photographs: one place cell per reference "
                                       "photograph, each query answered, beside ORB on the same images")
    ph.add_argument("manifest", help="CSV with the columns file,x,y,heading_deg,role (role: ref or query; x, y in "
                                     "metres; heading_deg: the compass reading of the image's column 0)")
    ph.add_argument("--config", default=None, help="a robotd TOML file: its [compass] tolerance and search, and "
                                                    "[camera] mirror_* keys with --frames")
    ph.add_argument("--frames", action="store_true", help="the images are the camera's circular frames, not "
                                                          "unwrapped panoramas")
    ph.add_argument("--equirect", action="store_true", help="the images are full 360 x 180 equirectangular ones "
                                                            "(a 360-degree camera's export): the band from 25 "
                                                            "degrees above to 35 below the horizon is cut out")
    ph.add_argument("--mirrored", action="store_true", help="the panoramas run counter-clockwise (left to right is "
                                                            "a turn to the left): flipped before the check")
    ph.add_argument("--no-orb", action="store_true", help="without the ORB matcher beside (faster)")
    ph.add_argument("-v", "--verbose", action="store_true", help="one line a query")
    ph.add_argument("--out", default=None, metavar="PLAN.png", help="also draw the check: references, queries "
                                                                     "right and wrong, the reference each took")
    ph.add_argument("--json", action="store_true", help="one JSON object: the figures and every query")
    ph.set_defaults(func=cmd_photos)
    sb = sub.add_parser("stop-base", help="send D,0,0 to a base and exit (for systemd ExecStopPost)")
    sb.add_argument("--port", required=True, help="device path, pyserial URL or can://IFACE/CH?tx=ID&rx=ID")
    sb.add_argument("--profile", default="koala", choices=sorted(PROFILES))
    sb.add_argument("--baudrate", type=_at_least(1), default=None, help="override the profile's baud rate")
    sb.add_argument("--timeout", type=_positive, default=0.2, help="seconds to wait for the 'd' reply")
    sb.add_argument("--retries", type=_at_least(0), default=2)
    sb.set_defaults(func=cmd_stop_base)

    mp = sub.add_parser("map", help="the learned cognitive map")
    map_sub = mp.add_subparsers(dest="map_cmd", required=True)
    ms = map_sub.add_parser("show", help="draw the map (places where they were recruited, transitions, goals, "
                                         "the robot) to a PNG, from a saved model or a live robot")
    src = ms.add_mutually_exclusive_group()
    src.add_argument("--state-dir", default=None, help="a robot's state directory (its model.npz)")
    src.add_argument("--model", default=None, metavar="FILE.npz", help="a saved model file")
    src.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                     help="zenoh endpoint of a live robot (default tcp/127.0.0.1:7447 when no file is given)")
    ms.add_argument("--name", default="robot", help="the live robot's name")
    ms.add_argument("--timeout", type=_positive, default=3.0, help="seconds to wait for the live robot's map")
    ms.add_argument("--truth", action="store_true", help="places at their true positions (simulator only)")
    ms.add_argument("--world", default=None, help="with --truth: draw this simulated world's walls behind")
    ms.add_argument("--out", default="map.png")
    ms.set_defaults(func=cmd_map_show)

    msg = sub.add_parser("messages", help="the messages robotd publishes and records, and their JSON Schemas")
    msg.add_argument("--schema", default=None, metavar="NAME", help="print one message's JSON Schema")
    msg.set_defaults(func=cmd_messages)

    exp = sub.add_parser("experiment", help="the paper's experiments on the simulator")
    exp_sub = exp.add_subparsers(dest="experiment", required=True)
    t1 = exp_sub.add_parser("table1", help="Table 1: place and transition cells in 1/2/4 rooms, beside the paper's")
    t1.add_argument("--animats", type=_at_least(1), default=10)
    t1.add_argument("--cycles", type=_at_least(1), default=50_000)
    t1.add_argument("--rt", type=_thresholds, default=[0.97], metavar="RT[,RT...]",
                    help="recognition threshold; several (0.95,0.97,0.98) run the table for each")
    t1.add_argument("--curve", action="store_true", help="also nbp, nbt and the ratio every --curve-every cycles")
    t1.add_argument("--curve-every", type=_at_least(1), default=10_000)
    t1.add_argument("--out", default=None, metavar="FILE.png", help="with --curve: draw it")
    t1.add_argument("--seed", type=_at_least(0), default=1)
    t1.add_argument("--workers", type=_at_least(1), default=None, help="processes (default: one per core)")
    t1.add_argument("--json", action="store_true")
    t1.add_argument("--shard", type=_shard, default=None, metavar="K/N",
                    help="with --records: only the animats K of every N (N machines, a file each; table1-pool "
                         "reads the N files as one table)")
    t1.add_argument("--records", default=None, metavar="FILE.jsonl",
                    help="one JSON line per animat as it ends, each animat a run of its own; run again with the "
                         "same file to go on where it stopped (from images 10 animats take hours)")
    t1.set_defaults(func=cmd_experiment)
    go = exp_sub.add_parser("goals", help="goal reaching after exploration: soft vs strict competition, beside a "
                                          "random-walk control")
    go.add_argument("--world", default="one-room")
    go.add_argument("--cycles", type=_at_least(0), default=50_000,
                    help="exploration cycles before the trials (section 4's 50,000; 0: a robot that never explored)")
    go.add_argument("--trials", type=_at_least(1), default=30, help="random starts per motivation")
    go.add_argument("--seed", type=_at_least(0), default=1)
    go.add_argument("--seeds", type=_at_least(1), default=3,
                    help="repeat exploration and trials for this many seeds (from --seed), pooled "
                         "(the defaults are #11's protocol: 30 starts x 3 seeds; an hour or more a world on 2 cores)")
    go.add_argument("--timeout", type=_at_least(1), default=3000, help="cycles a trial may take")
    go.add_argument("--workers", type=_at_least(1), default=None,
                    help="processes: the seeds' explorations, then each need and mode's trials (default: one per core)")
    go.add_argument("--param", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="a model parameter other than its default, e.g. motivation.source_cells=false (repeatable; "
                         "the run's records and table say which)")
    go.add_argument("--records", default=None, metavar="FILE.jsonl",
                    help="write every trial as a JSON line (as each need and mode ends), for goals-pool")
    go.add_argument("--json", action="store_true")
    go.set_defaults(func=cmd_experiment)
    gp = exp_sub.add_parser("goals-pool", help="one goals table from the --records files of runs made apart "
                                               "(other seeds, other days): the trials pooled")
    gp.add_argument("files", nargs="+", metavar="FILE.jsonl")
    gp.add_argument("--json", action="store_true")
    gp.set_defaults(func=cmd_experiment)
    tp = exp_sub.add_parser("table1-pool", help="the Table 1 of table1 --records files as they are kept "
                                                "(whatever the code is now; the records' code versions named)")
    tp.add_argument("files", nargs="+", metavar="FILE.jsonl")
    tp.add_argument("--out", default=None, metavar="FILE.png", help="draw the convergence curve the records hold")
    tp.add_argument("--json", action="store_true")
    tp.set_defaults(func=cmd_experiment)
    fg = exp_sub.add_parser("figures", help="PNGs like the paper's Fig. 3, 5, 6, 7 and 8")
    fg.add_argument("--out", required=True, help="directory to write into")
    fg.add_argument("--world", default="one-room")
    fg.add_argument("--cycles", type=_at_least(1), default=20_000)
    fg.add_argument("--seed", type=_at_least(0), default=1)
    fg.set_defaults(func=cmd_experiment)
    rc = exp_sub.add_parser("recognition", help="place recognition after exploration: rotation, place fields, "
                                                "new poses, saturation (and robustness with --noise)")
    rc.add_argument("--world", default="one-room")
    rc.add_argument("--cycles", type=_at_least(2), default=50_000, help="exploration cycles")
    rc.add_argument("--seed", type=_at_least(0), default=1)
    rc.add_argument("--poses", type=_at_least(1), default=200, help="new poses asked after the exploration")
    rc.add_argument("--noise", default=None, metavar="K=V,...",
                    help="degraded sensing: miss=0.1,gain=0.3,sensor_sd=6,occluder=1,azimuth_deg=2,lamp=0.4,"
                         "compass_deg=5,struts=3,exposure_ms=20 (any subset); the clean run is made too and compared")
    rc.add_argument("--json", action="store_true")
    rc.set_defaults(func=cmd_experiment)
    fs = exp_sub.add_parser("field", help="the neural field's merge, bifurcation and hysteresis for two inputs "
                                          "(Fig. 7), swept both ways")
    fs.add_argument("--max", type=_angle, default=120.0, help="largest separation of the inputs, degrees")
    fs.add_argument("--step", type=_angle, default=5.0, help="separation step, degrees")
    fs.add_argument("--out", default=None, metavar="FILE.png", help="also draw the figure")
    fs.add_argument("--json", action="store_true")
    fs.set_defaults(func=cmd_experiment)
    pf = exp_sub.add_parser("placefield", help="a place cell's activity against the distance to where it was "
                                               "learned (Fig. 2), beside the same cells read from far away")
    pf.add_argument("--world", default="one-room")
    pf.add_argument("--cycles", type=_at_least(1), default=5000, help="exploration cycles before the cells")
    pf.add_argument("--seed", type=_at_least(0), default=1)
    pf.add_argument("--spots", type=_at_least(1), default=10, help="cells learned, each at a random place")
    pf.add_argument("--out", default=None, metavar="FILE.png", help="also draw the figure")
    pf.add_argument("--json", action="store_true")
    pf.set_defaults(func=cmd_experiment)
    js = exp_sub.add_parser("joystick", help="Fig. 8: a joystick says 'go straight' towards an obstacle; the "
                                             "trajectory and the neural field where it is free and where it turns")
    js.add_argument("--world", default="one-room")
    js.add_argument("--start", default="0.5,1.25", metavar="X,Y", help="start position, metres")
    js.add_argument("--heading", type=_finite, default=90.0, help="the joystick's heading, degrees from north")
    js.add_argument("--cycles", type=_at_least(2), default=160)
    js.add_argument("--seed", type=_at_least(0), default=1)
    js.add_argument("--out", default=None, metavar="FILE.png", help="also draw the figure")
    js.add_argument("--json", action="store_true")
    js.set_defaults(func=cmd_experiment)
    lt = exp_sub.add_parser("latent", help="latent learning: explore with needs off, then reach each source, "
                                           "beside a robot that never explored")
    lk = exp_sub.add_parser("links", help="link reinforcement and decay (section 5) against fixed links: "
                                          "their effect on the paths to the goals")
    for sp in (lt, lk):  # an exploration, then goal trials
        sp.add_argument("--world", default="one-room")
        sp.add_argument("--cycles", type=_at_least(1), default=20_000, help="exploration cycles")
        sp.add_argument("--trials", type=_at_least(1), default=10, help="starts per need")
        sp.add_argument("--timeout", type=_at_least(1), default=3000, help="cycles a trial may take")
        sp.add_argument("--seed", type=_at_least(0), default=1)
        sp.add_argument("--json", action="store_true")
        sp.set_defaults(func=cmd_experiment)
    sw = exp_sub.add_parser("sweep", help="an experiment over worlds x parameter values x seeds, one job (and one "
                                          "JSON file) each; resumes where it stopped; local processes or Dask")
    sw.add_argument("--experiment", default="table1", choices=["table1", "recognition", "goals"])
    sw.add_argument("--param", action="append", default=[], metavar="SECTION.FIELD=V1,V2",
                    help="model parameter values, e.g. place.rt=0.95,0.97,0.98 or plan.strict=true,false")
    sw.add_argument("--seeds", type=_at_least(1), default=10, help="seeds 1..N per cell")
    sw.add_argument("--worlds", default="one-room,two-rooms,four-rooms")
    sw.add_argument("--cycles", type=_at_least(2), default=50_000, help="exploration cycles a job")
    sw.add_argument("--animats", type=_at_least(1), default=10, help="table1: animats a job")
    sw.add_argument("--trials", type=_at_least(1), default=10, help="goals: starts per need")
    sw.add_argument("--noise", default=None, metavar="K=V,...",
                    help="recognition: degraded sensing, as recognition --noise (the clean run is made too)")
    sw.add_argument("--out", required=True, metavar="DIR", help="one JSON file a job, and summary.json")
    sw.add_argument("--executor", default=None, metavar="tcp://SCHEDULER:8786",
                    help="a Dask scheduler (robotd[cluster]); default: local processes")
    sw.add_argument("--workers", type=_at_least(1), default=None, help="local processes (default: one per core)")
    sw.add_argument("--json", action="store_true", help="print the summary as JSON")
    sw.set_defaults(func=cmd_sweep)
    for sp in (t1, rc):
        sp.add_argument("--param", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                        help="a model parameter other than its default, e.g. map.max_jump_m=0 (repeatable; "
                             "the output says which)")
    for sp in (t1, go, fg, rc, pf, lt, lk, sw):
        sp.add_argument("--landmarks", default="vision", choices=list(LANDMARK_MODES),
                        help="vision (default: rendered camera frames through the vision stage) or abstract "
                             "(the simulator's exact landmark ids: fast, experimental)")
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except BrokenPipeError:
        # the reader of our output went away (`robotd experiment ... | head`): nothing of ours failed, so no
        # traceback; stdout goes to /dev/null so that the interpreter's flush at exit does not raise again, and
        # the exit status is the shell's for a writer stopped by SIGPIPE (128 + 13). Only then: a pipe or socket
        # of our own that breaks (a worker process, a link) is an error with its traceback.
        if not _stdout_gone():
            raise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


def _stdout_gone() -> bool:
    """Whether standard output is a pipe whose reader has closed it (poll's POLLERR on its write end)."""
    import select

    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # replaced by an object with no descriptor (a test's capture)
        return False
    poller = select.poll()
    poller.register(fd, select.POLLOUT)
    return any(events & select.POLLERR for _, events in poller.poll(0))


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    from . import logs

    logs.setup(fmt=getattr(args, "log_format", "auto"))  # to stderr (the journal under systemd, with levels)
    if getattr(args, "connect", "absent") is None:
        args.connect = ["tcp/127.0.0.1:7447"]
    from drivers.errors import DriverError
    from sim_backend.world import WorldError

    # The error family (robotd.errors) and the lower layers' own errors are reported in one line;
    # anything else is a bug and keeps its traceback.
    try:
        return args.func(args)
    except RobotdError as e:
        print(f"robotd {args.command}: {e}", file=sys.stderr)
        return e.exit_code
    except WorldError as e:  # a bad world preset or file: a usage error
        print(f"robotd {args.command}: {e}", file=sys.stderr)
        return 2
    except DriverError as e:  # e.g. the base does not answer at start: systemd restarts us (on-failure)
        print(f"robotd {args.command}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
