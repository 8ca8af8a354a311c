"""The standard ``main()`` of a heli-afsmc node (the rclpy demos' pattern, Jazzy-safe)."""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from heli_common.rosenv import apply_network_defaults


class FatalNodeError(RuntimeError):
    """Raised from a callback when the node cannot go on (e.g. the disk is full): main() prints
    the one-line reason and exits with status 1."""


def spin_node(node_factory, name: str, args=None) -> int:
    """The standard main(): init, spin one node on a SingleThreadedExecutor, clean shutdown."""
    apply_network_defaults()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        code = 2
    except FatalNodeError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
