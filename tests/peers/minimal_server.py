"""A separate process for the cross-process tests: echoes GestureCommand from /ping to
/pong (hand flipped, frame_id tagged), serves SetMode and an Execute action that runs
known commands in a few feedback steps and rejects unknown words."""
import sys
import time

import rclpy
from rclpy.action import ActionServer, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node

from morphoarms_msgs.action import Execute
from morphoarms_msgs.msg import GaitStatus, GestureCommand
from morphoarms_msgs.srv import SetMode
from morphoarms_ros.vocabulary import COMMANDS


class MinimalServer(Node):
    def __init__(self):
        super().__init__("minimal_server")
        self.mode = GaitStatus.LOCOMOTION
        self.pong = self.create_publisher(GestureCommand, "/pong", 10)
        self.create_subscription(GestureCommand, "/ping", self.on_ping, 10)
        self.create_service(SetMode, "/gait/set_mode", self.on_set_mode)
        ActionServer(self, Execute, "/gait/execute", self.execute,
                     goal_callback=lambda goal: GoalResponse.ACCEPT,
                     callback_group=ReentrantCallbackGroup())

    def on_ping(self, msg: GestureCommand):
        msg.hand = GestureCommand.LEFT if msg.hand == GestureCommand.RIGHT else GestureCommand.RIGHT
        msg.header.frame_id = msg.header.frame_id + "/echoed"
        self.pong.publish(msg)

    def on_set_mode(self, request, response):
        if request.mode not in (SetMode.Request.LOCOMOTION, SetMode.Request.MANIPULATION):
            response.success, response.message = False, f"unknown mode {request.mode}"
        else:
            self.mode = request.mode
            response.success, response.message = True, "ok"
        response.mode = self.mode
        return response

    def execute(self, goal_handle):
        command = goal_handle.request.command
        result = Execute.Result()
        if command not in COMMANDS:
            goal_handle.abort()
            result.accepted, result.finished, result.reason = False, False, f"unknown command {command!r}"
            return result
        for step in range(1, 5):
            goal_handle.publish_feedback(Execute.Feedback(primitive=command, progress=step / 4))
            time.sleep(0.02)
        goal_handle.succeed()
        result.accepted, result.finished = True, True
        return result


def main():
    rclpy.init()
    node = MinimalServer()
    executor = MultiThreadedExecutor(num_threads=2)
    executor.add_node(node)
    print("ready", flush=True)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
