"""The operator station's parameters (config/station.yaml equals these defaults)."""
from __future__ import annotations

from firmware_bridge.params import ParamSpec

STATION_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("interface", "127.0.0.1", "Address the page is served on. Anything but loopback "
              "needs allow_remote and then a token for every button.", read_only=True),
    ParamSpec("port", 8080, "TCP port of the page (0 picks a free one).", (0, 65535), read_only=True),
    ParamSpec("allow_remote", False, "Allow a non-loopback interface (the page then needs the "
              "token to press buttons; without it, view-only).", read_only=True),
    ParamSpec("token_file", "", "File holding the token (mode 0600). Empty: a token is generated "
              "and printed once when one is needed.", read_only=True),
    ParamSpec("require_token", False, "Ask for the token on loopback too.", read_only=True),
    ParamSpec("gestures_file", "gestures.yaml", "The gesture_node params file the joysticks and "
              "the binding sheet are drawn from (threshold, release, hold time, mirror, bindings).",
              read_only=True),
    ParamSpec("gesture_poll_period", 2.0, "How often the gesture node's live parameters are read "
              "back, so the joysticks follow a changed threshold (s).", (0.1, 60.0), read_only=True),
    ParamSpec("gait_type_parameter", "gait.type", "gait_node's parameter the gait-type switch "
              "sets (its choices are read from the parameter's descriptor; empty: no switch).",
              read_only=True),
    ParamSpec("service_timeout", 5.0, "How long a button waits for its service, discovery and "
              "answer together (s).", (0.1, 60.0)),
    ParamSpec("diagnostics_period", 1.0, "Period of /diagnostics (s).", (0.1, 60.0), read_only=True),
)
