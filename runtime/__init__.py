"""The runtime: the loop and its drivers, the bus and its adapters, knowledge, planning, learning, the command line."""
