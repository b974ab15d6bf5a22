"""A byte-level emulator of a Dynamixel XM430 servo chain behind a pseudo-terminal."""

from .chain import ServoChain, TraceEvent
from .clock import RealClock, ScaledClock, SimClock
from .faults import FaultSpec, parse_faults
from .servo import EmulatedServo, Realism

__all__ = ["ServoChain", "TraceEvent", "RealClock", "ScaledClock", "SimClock", "FaultSpec", "parse_faults", "EmulatedServo",
           "Realism"]
