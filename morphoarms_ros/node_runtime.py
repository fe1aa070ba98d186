"""Starting and stopping a node the same way everywhere (console script, ros2 run, tests).

Stopping: rclpy's own signal handlers are not installed. They shut the context down
the moment SIGINT arrives, under whatever is running: the executor, building a wait set,
failed with ``RCLError: failed to initialize wait set``, and a node's I/O thread with
``publisher's context is invalid`` (the issue also saw a hang until a second Ctrl-C).
Instead SIGINT and SIGTERM only ask for a stop (:class:`StopSignals`); the spin loop sees
the request within :data:`POLL_PERIOD` and shuts the executor, the node's I/O
(``close()``), the node and the context down in that order on the main thread. A second
signal while stopping ends the process the default way.
"""
from __future__ import annotations

import os
import signal
import sys
from typing import Callable, Sequence

#: How often the spin loop looks for a stop request (s): the longest a stop waits.
POLL_PERIOD = 0.1


class StopSignals:
    """While installed, SIGINT and SIGTERM set :attr:`requested` instead of raising;
    the second one gets the default action (Ctrl-C twice always ends the process)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.requested: int | None = None
        self._previous = {}

    def install(self) -> "StopSignals":
        for signum in self.SIGNALS:
            self._previous[signum] = signal.signal(signum, self._on_signal)
        return self

    def _on_signal(self, signum, frame) -> None:
        if self.requested is not None:
            signal.signal(signum, signal.SIG_DFL)
            signal.raise_signal(signum)
            return
        self.requested = signum

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def __enter__(self) -> "StopSignals":
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()


def init_rclpy(args: Sequence[str] | None, context=None) -> str | None:
    """``rclpy.init`` without rclpy's signal handlers; returns None, or one line saying
    why the ROS arguments (a params file, a remapping) were refused."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=None if args is None else list(args), context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:
        kind = type(exc).__name__
        if kind == "UnknownROSArgsError":  # e.g. --ros-args --bogus
            return f"cannot start: unknown ROS arguments {exc}"
        if kind != "RCLError":  # a params file or an argument rcl cannot parse
            raise
        return "cannot start: " + " ".join(str(exc).split())
    return None


#: Which executor the nodes spin on: rclpy's EventsExecutor ("events", the default:
#: about half the robot side's CPU, and the operator's latency within its aim, in
#: docs/benchmarks.md) or its SingleThreadedExecutor ("single": rclpy files the
#: EventsExecutor under experimental in Jazzy, so the stable one stays a choice). `up
#: --executor` sets it for the nodes it starts.
EXECUTOR_ENV = "MORPHOARMS_EXECUTOR"
EXECUTORS = ("events", "single")
DEFAULT_EXECUTOR = "events"


def executor_kind() -> str:
    return os.environ.get(EXECUTOR_ENV) or DEFAULT_EXECUTOR


def executor_refusal() -> str | None:
    """One sentence if $MORPHOARMS_EXECUTOR names no executor, else None."""
    kind = executor_kind()
    if kind in EXECUTORS:
        return None
    return f"${EXECUTOR_ENV} is {kind!r}; choose {' or '.join(EXECUTORS)} (or leave it unset)"


def run_node(make_node: Callable[[], "object"], args: Sequence[str] | None = None,
             threads: int = 1, exit_process: bool = True) -> int:
    """Init rclpy, build the node, spin until SIGINT or SIGTERM, then shut down cleanly.

    ``threads`` > 1 spins a MultiThreadedExecutor (for nodes whose action callbacks wait).
    Calls ``node.close()`` if the node has one (to release ports and sockets) before
    destroying it. The exit code is 0 on a requested stop, 1 if the node did not start (a
    bad parameter or an unusable device: one line on stderr, no traceback).

    With ``exit_process`` (a console script's ``main``) the process then ends at once
    with that code (:func:`exit_now`); otherwise the code is returned.
    """
    with StopSignals() as stop:
        import rclpy
        from rclpy.exceptions import ParameterException
        from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                                     SingleThreadedExecutor)

        refused = executor_refusal() or init_rclpy(sys.argv if args is None else args)
        if refused:
            print(f"error: {refused}", file=sys.stderr)
            return 1
        node = None
        if executor_kind() == "events":
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        else:
            executor = (MultiThreadedExecutor(num_threads=threads) if threads > 1
                        else SingleThreadedExecutor())
        code = 0
        try:
            if stop.requested is None:
                node = make_node()
                executor.add_node(node)
            while stop.requested is None:
                executor.spin_once(timeout_sec=POLL_PERIOD)
        except ExternalShutdownException:
            pass
        except (ValueError, OSError, ParameterException) as exc:
            # Bad parameters (ours, or rclpy's own such as use_sim_time) or an unusable
            # device: one clear line, not a traceback.
            print(f"error: {exc}", file=sys.stderr)
            code = 1
        finally:
            executor.shutdown()
            if node is not None:
                close = getattr(node, "close", None)
                if callable(close):
                    close()
                node.destroy_node()
            rclpy.try_shutdown()
    if exit_process:
        exit_now(code)
    return code


def exit_now(code: int) -> None:
    """End the process with ``code`` once everything is shut down, skipping the exit-time
    teardown of the native libraries: Fast DDS's and LTTng's static destructors took
    0.2 to 0.4 s here, nearly 2 s on a loaded machine, and release nothing that the
    orderly shutdown has not released already. Python's and C's output buffers are
    flushed first, so no log line is lost."""
    import ctypes
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing left to say to it
            pass
    try:
        ctypes.CDLL(None).fflush(None)  # rcutils logs through C stdio
    except OSError:
        pass
    os._exit(code)
