"""Words shared by every layer: the command vocabulary, the gait modes, the hands.

The numeric values equal the constants of morphoarms_msgs (GaitStatus, GestureCommand).
"""
from __future__ import annotations

import enum

COMMANDS: tuple[str, ...] = (
    "step_forward", "step_backward", "step_left", "step_right",
    "rotate_left", "rotate_right", "cancel_rotation", "switch_mode",
    "arm_forward", "arm_backward", "arm_left", "arm_right", "arm_up", "arm_down",
    "gripper_open", "gripper_close",
)
STEP_COMMANDS = COMMANDS[0:4]
ROTATE_COMMANDS = COMMANDS[4:6]
ARM_COMMANDS = COMMANDS[8:14]
GRIPPER_COMMANDS = COMMANDS[14:16]


class Mode(enum.IntEnum):
    LOCOMOTION = 0
    MANIPULATION = 1
    TRANSITION = 2

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def parse(cls, text: str) -> "Mode":
        try:
            return cls[text.strip().upper()]
        except KeyError:
            raise ValueError(f"unknown mode {text!r}; expected one of "
                             f"{', '.join(m.label for m in cls)}") from None


class Hand(enum.IntEnum):
    LEFT = 0
    RIGHT = 1

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def parse(cls, text: str) -> "Hand":
        try:
            return cls[text.strip().upper()]
        except KeyError:
            raise ValueError(f"unknown hand {text!r}; expected left or right") from None


def check_command(word: str) -> str:
    """Return ``word`` if it is in the vocabulary, else raise ValueError naming it."""
    if word not in COMMANDS:
        raise ValueError(f"unknown command {word!r}; the vocabulary is: {' '.join(COMMANDS)}")
    return word
