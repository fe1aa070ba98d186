"""``morphoarms mocap-sim``: play a scripted or recorded hand trajectory as tracker data:
Vicon UDP Object Stream datagrams, JSON lines, or a NatNet server (OptiTrack Motive) that
the relay's ``optitrack`` source connects to."""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass

from morphoarms_ros.commands._arguments import integer, nonempty, real


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "mocap-sim", help="play hand trajectories as tracker data (Vicon UDP, JSON lines, NatNet)",
        description="Play a scripted or recorded hand trajectory in real time as tracker "
                    "data: Vicon Tracker UDP Object Stream datagrams or JSON lines sent to "
                    "--port, or (--format natnet) a NatNet server on command port --port that "
                    "the relay's optitrack source connects to. Only to loopback unless "
                    "--allow-remote. Exits 1 when nothing receives the data.")
    parser.add_argument("--port", type=integer(),
                        help="vicon/json: destination UDP port (required); natnet: the command "
                             "port to serve (default 1510)")
    parser.add_argument("--host", default="127.0.0.1", type=nonempty("address"), help="destination address (default 127.0.0.1)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="allow a destination that is not a loopback address")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--script", default=None, type=nonempty("script name"),
                        help="a named script (default walk); --list-scripts shows them")
    source.add_argument("--trajectory", default=None, type=nonempty(),
                        help="a CSV trajectory (t,left_x,...,right_z in the operator frame, m)")
    parser.add_argument("--list-scripts", action="store_true", help="list the named scripts")
    parser.add_argument("--gait-params", default="gait.yaml", type=nonempty(),
                        help="gait parameter file whose timings the scripts follow (default "
                             "the shipped config/gait.yaml)")
    parser.add_argument("--rate", type=real(), default=100.0, help="script sample rate, Hz (default 100)")
    parser.add_argument("--speed", type=real(), default=1.0,
                        help="playback speed factor (default 1: real time); 0 sends as fast as possible")
    parser.add_argument("--left-object", default="left_glove", type=nonempty("tracker name"),
                        help="tracker name of the left glove, as the relay's left_object (default left_glove)")
    parser.add_argument("--right-object", default="right_glove", type=nonempty("tracker name"),
                        help="tracker name of the right glove, as the relay's right_object (default right_glove)")
    parser.add_argument("--axis-map", default="x,y,z",
                        help="the relay's axis_map, so positions arrive as scripted (default x,y,z)")
    parser.add_argument("--format", choices=("vicon", "json", "natnet"), default="vicon",
                        help="vicon: UDP Object Stream (the relay's vicon_udp source, default); json: "
                             "JSON lines (json); natnet: a NatNet server (optitrack)")
    parser.add_argument("--buffer-size", type=integer(), default=0,
                        help="vicon: zero-pad each datagram to this many bytes as Tracker does "
                             "(256, 512, 1024; default 0: no padding)")
    parser.add_argument("--data-port", type=integer(), default=1511,
                        help="natnet: the data port announced to clients (default 1511)")
    parser.add_argument("--natnet-version", choices=("3.1", "4.1"), default="3.1",
                        help="natnet: the protocol version served, 3.1 (Motive 2, default) or "
                             "4.1 (Motive 3)")
    parser.add_argument("--wait", type=real(), default=30.0,
                        help="natnet: how long to wait for a client to connect, s (default 30)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from morphoarms_ros import hand_scripts

    if args.list_scripts:
        for name, build in hand_scripts.SCRIPTS.items():
            summary = " ".join((build.__doc__ or "").split()).split(". ")[0]
            print(f"{name}{': ' + summary if summary else ''}")
        return 0
    try:
        if args.format == "natnet":
            args.port = 1510 if args.port is None else args.port
        if args.port is None:
            raise ValueError("--port is required")
        check_destination(args.host, args.port, args.allow_remote)
        if not (0 < args.rate <= 2000):
            raise ValueError(f"--rate must be in (0, 2000] Hz, not {args.rate}")
        if not (0 <= args.speed <= 1000):
            raise ValueError(f"--speed must be in [0, 1000], not {args.speed}")
        if not (args.buffer_size == 0 or 64 <= args.buffer_size <= 65507):
            raise ValueError(f"--buffer-size must be 0 or in [64, 65507], not {args.buffer_size}")
        if not (0 < args.wait <= 3600):
            raise ValueError(f"--wait must be in (0, 3600], not {args.wait}")
        if not 0 < args.data_port < 65536:
            raise ValueError(f"--data-port {args.data_port} is out of range")
        if args.trajectory:
            frames = hand_scripts.load_trajectory(args.trajectory)
        else:
            name = args.script or "walk"
            if name not in hand_scripts.SCRIPTS:
                raise ValueError(f"unknown script {name!r}; choose from {', '.join(hand_scripts.SCRIPTS)}")
            frames = hand_scripts.SCRIPTS[name](args.rate, gait_core(args.gait_params))
        from morphoarms_ros.mocap import OperatorFrame

        frame = OperatorFrame(args.axis_map)
        objects = {"left": args.left_object, "right": args.right_object}
        if args.format == "natnet":
            version = tuple(int(v) for v in args.natnet_version.split(".")) + (0, 0)
            report = serve_natnet(frames, args.host, args.port, args.data_port, objects, frame,
                                  args.speed, args.wait, version)
        else:
            report = send_frames(frames, args.host, args.port, objects, frame, args.speed,
                                 args.format, pad_to=args.buffer_size)
    except (ValueError, OSError) as exc:
        print(f"mocap-sim: {exc}", file=sys.stderr)
        return 2
    if report.refused:
        print(f"mocap-sim: warning: {report.refused} of {report.sent} datagrams were refused: "
              f"nothing listens on {args.host}:{report.port} (is the relay running, on that "
              f"port and source?)", file=sys.stderr)
        return 1
    print(f"mocap-sim: sent {report.sent} datagrams to {args.host}:{report.port}")
    return 0


def gait_core(gait_params: str):
    """A fresh gait core with the robot's configuration, for the scripts' timing."""
    from morphoarms_ros.gait import GaitConfig, GaitEngine

    return GaitEngine(GaitConfig.from_files(gait_file=gait_params))


def check_destination(host: str, port: int, allow_remote: bool) -> None:
    """Refuse a non-loopback destination unless allowed (keeps demos on this machine)."""
    import ipaddress
    import socket

    if not 0 < port < 65536:
        raise ValueError(f"port {port} is out of range")
    try:
        address = ipaddress.ip_address(socket.gethostbyname(host))
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot resolve {host!r}: {exc}") from None
    if not address.is_loopback and not allow_remote:
        raise ValueError(f"{host} is not a loopback address; pass --allow-remote to send there")


@dataclass(frozen=True)
class SendReport:
    """``sent`` datagrams, of which ``refused`` came back as ICMP port unreachable (nothing
    listening), to ``port``."""
    sent: int
    refused: int
    port: int


def _paced(frames, speed: float):
    """(number, frame) at the frames' times divided by ``speed`` (0: no pacing)."""
    start = time.monotonic()
    origin = frames[0].t if frames else 0.0
    for number, hand_frame in enumerate(frames):
        if speed > 0:
            delay = start + (hand_frame.t - origin) / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        yield number, hand_frame


def send_frames(frames, host: str, port: int, objects: dict[str, str], frame,
                speed: float = 1.0, fmt: str = "vicon", start_frame: int = 0,
                pad_to: int = 0) -> SendReport:
    """Send each HandFrame as one datagram (Vicon: both objects; JSON: one line each) on a
    connected UDP socket, so a datagram nobody receives comes back refused."""
    import socket

    from morphoarms_ros.gestures import HANDS
    from morphoarms_ros.mocap import build_vicon_datagram, json_line

    sent = refused = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.connect((host, port))
        for number, hand_frame in _paced(frames, speed):
            number += start_frame
            if fmt == "json":
                payload = b"".join(
                    json_line(objects[hand], frame.to_tracker(p) if (p := hand_frame.position(hand)) else None,
                              number) for hand in HANDS)
            else:
                payload = build_vicon_datagram(number, [
                    (objects[hand],
                     tuple(1000.0 * v for v in frame.to_tracker(p)) if (p := hand_frame.position(hand)) else None,
                     (0.0, 0.0, 0.0)) for hand in HANDS], pad_to=pad_to)
            refused += _send(sock, payload)
            sent += 1
        refused += _pending_refusal(sock)
    return SendReport(sent, refused, port)


def _send(sock, payload: bytes) -> int:
    """1 if the kernel reported the previous datagram refused (this one is sent again)."""
    try:
        sock.send(payload)
        return 0
    except ConnectionRefusedError:
        try:
            sock.send(payload)
        except ConnectionRefusedError:
            pass
        return 1


def _pending_refusal(sock) -> int:
    time.sleep(0.05)  # the ICMP answer to the last datagram, if any
    sock.setblocking(False)
    try:
        sock.recv(1)
    except ConnectionRefusedError:
        return 1
    except (BlockingIOError, OSError):
        pass
    return 0


def serve_natnet(frames, host: str, command_port: int, data_port: int, objects: dict[str, str],
                 frame, speed: float = 1.0, wait: float = 30.0,
                 version: tuple[int, int, int, int] = (3, 1, 0, 0)) -> SendReport:
    """Serve NatNet on ``command_port``; once a client connects, stream the frames to it
    (positions in metres, tracker axes). ValueError if no client connects within ``wait``."""
    from morphoarms_ros.gestures import HANDS
    from morphoarms_ros.mocap.natnet import NatNetServer

    names = [objects[hand] for hand in HANDS]
    with NatNetServer(names, command_port=command_port, data_port=data_port, host=host,
                      version=version) as server:
        print(f"mocap-sim: NatNet server on {host}:{server.command_port} (data port {data_port}); "
              f"waiting up to {wait:g} s for a client", flush=True)
        if not server.wait_for_client(wait):
            raise ValueError(f"no NatNet client connected to {host}:{server.command_port} within "
                             f"{wait:g} s (start the relay with source optitrack and "
                             f"motioncapture.command_port {server.command_port})")
        time.sleep(0.5)  # the client binds its data port just after the model definitions
        sent = 0
        for number, hand_frame in _paced(frames, speed):
            server.send_frame(number, [
                (objects[hand], frame.to_tracker(p) if (p := hand_frame.position(hand)) else None,
                 (0.0, 0.0, 0.0, 1.0)) for hand in HANDS])
            sent += 1
        return SendReport(sent, server.refused, data_port)
