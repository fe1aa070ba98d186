"""Starting and stopping a node the same way everywhere (console script, ros2 run, tests)."""
from __future__ import annotations

import signal
import sys
from typing import Callable, Sequence


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


def run_node(make_node: Callable[[], "object"], args: Sequence[str] | None = None,
             threads: int = 1) -> int:
    """Init rclpy, build the node, spin until Ctrl-C or SIGTERM, then shut down cleanly.

    ``threads`` > 1 spins a MultiThreadedExecutor (for nodes whose action callbacks wait).
    Calls ``node.close()`` if the node has one (to release ports and sockets) before
    destroying it. Returns the exit code: 0 on a requested stop, 1 if the node did not start.
    """
    import rclpy
    from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                                 SingleThreadedExecutor)

    rclpy.init(args=list(sys.argv if args is None else args))
    # SIGTERM (systemd, a test harness) stops the node as Ctrl-C does.
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    node = None
    executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else SingleThreadedExecutor()
    code = 0
    try:
        node = make_node()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError) as exc:
        # Bad parameters or an unusable device: one clear line, not a traceback.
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
    return code
