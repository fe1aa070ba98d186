"""The serial link to the MorphoGear STM32: protocols, servo models, transport.

ROS-free on purpose: the node, the simulator, the replay and the tests share it.
"""
