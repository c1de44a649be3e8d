"""The palm_interfaces and geometry_msgs classes that ros_convert builds messages with."""
from __future__ import annotations

from geometry_msgs.msg import Point

from palm_interfaces.msg import PalmState, PlanStep
from palm_interfaces.srv import PlanHoming
from palm_planner.ros_convert import MessageTypes


def message_types() -> MessageTypes:
    return MessageTypes(state=PalmState, step=PlanStep, point=Point, request=PlanHoming.Request)
