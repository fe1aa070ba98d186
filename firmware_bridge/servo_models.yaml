# Dynamixel servo models as data (as ROBOTIS keeps its control tables as files).
# ticks: positions the servo resolves over span_deg; centre: the tick of the middle
# position; min_tick / max_tick: the goal positions the servo accepts.
# speed_unit_rpm: one unit of Moving Speed (Protocol 1.0 address 32), 0 means "maximum".
MX-28:
  ticks: 4096
  span_deg: 360.0
  centre: 2048
  min_tick: 0
  max_tick: 4095
  speed_unit_rpm: 0.114
MX-64:
  ticks: 4096
  span_deg: 360.0
  centre: 2048
  min_tick: 0
  max_tick: 4095
  speed_unit_rpm: 0.114
MX-106:
  ticks: 4096
  span_deg: 360.0
  centre: 2048
  min_tick: 0
  max_tick: 4095
  speed_unit_rpm: 0.114
AX-12A:
  ticks: 1024
  span_deg: 300.0
  centre: 512
  min_tick: 0
  max_tick: 1023
  speed_unit_rpm: 0.111
