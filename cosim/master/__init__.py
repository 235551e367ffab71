"""The co-simulation master: participants, systems, the fixed-step algorithm.

It knows participants, time, types and connections: nothing of what they model.
"""
from cosim.master.execution import Execution, Manipulator, Observer, RunResult, StopRun
from cosim.master.participant import Participant, Port, ports
from cosim.master.system import Connection, System, connect_matching

__all__ = ["Connection", "Execution", "Manipulator", "Observer", "Participant", "Port", "RunResult", "StopRun",
           "System", "connect_matching", "ports"]
