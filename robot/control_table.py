"""The XM430-W350-T control table, as data (ROBOTIS e-Manual, ``docs/en/dxl/x/xm430-w350.md``).

Both the bus (which addresses to write) and the emulator (sizes, access, ranges, defaults) read
this table; no address appears in logic elsewhere. ``Item.low``/``high`` are the static ranges
(Data Range error); limits that depend on other items (Goal Position within Min/Max Position
Limit, Goal Current within Current Limit...) are ``Item.limit_items`` (Data Limit error).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Item:
    """One control-table entry. ``access`` is "R" or "RW"; EEPROM items lock while torque is on."""

    name: str
    address: int
    size: int
    access: str
    default: int
    low: int = 0
    high: int = 0
    signed: bool = False
    eeprom: bool = False
    limit_items: tuple[str, str] | None = None  # (low item or "-high item", high item)
    choices: tuple[int, ...] | None = None  # the only values accepted, where the range has holes

    @property
    def writable(self) -> bool:
        return self.access == "RW"


@dataclass(frozen=True)
class ControlTable:
    model_name: str
    model_number: int
    firmware_version: int
    items: tuple[Item, ...]
    by_name: dict = field(init=False, repr=False, compare=False)
    by_address: dict = field(init=False, repr=False, compare=False)
    size: int = field(init=False, repr=False, compare=False)  # bytes from address 0 to the end of the last item
    _spans: dict = field(init=False, repr=False, compare=False)  # (address, length) -> items_in, as asked
    #: name -> (address, end address, signed): where each item's bytes are, for reads of memory
    layout: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "by_name", {i.name: i for i in self.items})
        object.__setattr__(self, "by_address", {i.address: i for i in self.items})
        object.__setattr__(self, "size", max(i.address + i.size for i in self.items))
        object.__setattr__(self, "_spans", {})
        object.__setattr__(self, "layout", {i.name: (i.address, i.address + i.size, i.signed) for i in self.items})

    def __getitem__(self, name: str) -> Item:
        return self.by_name[name]

    def items_in(self, address: int, length: int) -> tuple[Item, ...]:
        """Items overlapping [address, address + length), in address order (found once per span:
        the table never changes, and a servo is asked the same few spans every control period)."""
        span = self._spans.get((address, length))
        if span is None:
            end = address + length
            span = tuple(i for i in self.items if i.address < end and address < i.address + i.size)
            if len(self._spans) < 4096:  # any span a client can name is cheap to find again
                self._spans[(address, length)] = span
        return span


def _e(name, address, size, default, low, high, signed=False, limits=None):
    return Item(name, address, size, "RW", default, low, high, signed, True, limits)


def _rw(name, address, size, default, low, high, signed=False, limits=None):
    return Item(name, address, size, "RW", default, low, high, signed, False, limits)


def _r(name, address, size, default=0, signed=False, eeprom=False):
    return Item(name, address, size, "R", default, signed=signed, eeprom=eeprom,
                low=-(1 << (8 * size - 1)) if signed else 0, high=(1 << (8 * size - 1)) - 1 if signed else (1 << 8 * size) - 1)


#: Indirect addressing: Indirect Address k (2 bytes) names any address from 64 to 661, and
#: Indirect Data k (1 byte) then reads and writes that byte. 1-28 and 29-56 are two blocks.
INDIRECT_BLOCKS = ((1, 168, 224), (29, 578, 634))  # (first k, its address item, its data item)
INDIRECT_PER_BLOCK = 28
INDIRECT_TARGETS = (64, 661)


def _indirect() -> list[Item]:
    items = []
    for first, addr0, data0 in INDIRECT_BLOCKS:
        for i in range(INDIRECT_PER_BLOCK):
            items.append(_rw(f"Indirect_Address_{first + i}", addr0 + 2 * i, 2, data0 + i, *INDIRECT_TARGETS))
            items.append(_rw(f"Indirect_Data_{first + i}", data0 + i, 1, 0, 0, 255))
    return items


def indirect_data_addresses() -> dict[int, int]:
    """Indirect Data address -> the address of its Indirect Address item."""
    return {data0 + i: addr0 + 2 * i for _, addr0, data0 in INDIRECT_BLOCKS for i in range(INDIRECT_PER_BLOCK)}


XM430_W350 = ControlTable(
    model_name="XM430-W350",
    model_number=1020,
    firmware_version=48,  # >= 45: Fast Sync Read and Fast Bulk Read
    items=(
        _r("Model_Number", 0, 2, 1020, eeprom=True),
        _r("Model_Information", 2, 4, 0, eeprom=True),
        _r("Firmware_Version", 6, 1, 48, eeprom=True),
        _e("ID", 7, 1, 1, 0, 252),
        _e("Baud_Rate", 8, 1, 1, 0, 7),
        _e("Return_Delay_Time", 9, 1, 250, 0, 254),
        _e("Drive_Mode", 10, 1, 0, 0, 13),
        Item("Operating_Mode", 11, 1, "RW", 3, 0, 16, eeprom=True, choices=(0, 1, 3, 4, 5, 16)),
        _e("Secondary_ID", 12, 1, 255, 0, 255),
        _e("Protocol_Type", 13, 1, 2, 1, 2),
        _e("Homing_Offset", 20, 4, 0, -1_044_479, 1_044_479, signed=True),
        _e("Moving_Threshold", 24, 4, 10, 0, 1023),
        _e("Temperature_Limit", 31, 1, 80, 0, 100),
        _e("Max_Voltage_Limit", 32, 2, 160, 95, 160),
        _e("Min_Voltage_Limit", 34, 2, 95, 95, 160),
        _e("PWM_Limit", 36, 2, 885, 0, 885),
        _e("Current_Limit", 38, 2, 1193, 0, 1193),
        _e("Velocity_Limit", 44, 4, 350, 0, 1023),
        _e("Max_Position_Limit", 48, 4, 4095, 0, 4095),
        _e("Min_Position_Limit", 52, 4, 0, 0, 4095),
        _e("Startup_Configuration", 60, 1, 0, 0, 3),
        _e("Shutdown", 63, 1, 52, 0, 255),
        _rw("Torque_Enable", 64, 1, 0, 0, 1),
        _rw("LED", 65, 1, 0, 0, 1),
        _rw("Status_Return_Level", 68, 1, 2, 0, 2),
        _r("Registered_Instruction", 69, 1),
        _r("Hardware_Error_Status", 70, 1),
        _rw("Velocity_I_Gain", 76, 2, 1920, 0, 16383),
        _rw("Velocity_P_Gain", 78, 2, 100, 0, 16383),
        _rw("Position_D_Gain", 80, 2, 0, 0, 16383),
        _rw("Position_I_Gain", 82, 2, 0, 0, 16383),
        _rw("Position_P_Gain", 84, 2, 800, 0, 16383),
        _rw("Feedforward_2nd_Gain", 88, 2, 0, 0, 16383),
        _rw("Feedforward_1st_Gain", 90, 2, 0, 0, 16383),
        _rw("Bus_Watchdog", 98, 1, 0, 0, 127),
        _rw("Goal_PWM", 100, 2, 0, -885, 885, signed=True, limits=("-PWM_Limit", "PWM_Limit")),
        _rw("Goal_Current", 102, 2, 0, -1193, 1193, signed=True, limits=("-Current_Limit", "Current_Limit")),
        _rw("Goal_Velocity", 104, 4, 0, -1023, 1023, signed=True, limits=("-Velocity_Limit", "Velocity_Limit")),
        _rw("Profile_Acceleration", 108, 4, 0, 0, 32767),
        _rw("Profile_Velocity", 112, 4, 0, 0, 32767),
        # In position mode (3) the goal must lie within Min/Max Position Limit; modes 4 and 5 take +-1,048,575.
        _rw("Goal_Position", 116, 4, 0, -1_048_575, 1_048_575, signed=True,
            limits=("Min_Position_Limit", "Max_Position_Limit")),
        _r("Realtime_Tick", 120, 2),
        _r("Moving", 122, 1),
        _r("Moving_Status", 123, 1),
        _r("Present_PWM", 124, 2, signed=True),
        _r("Present_Current", 126, 2, signed=True),
        _r("Present_Velocity", 128, 4, signed=True),
        _r("Present_Position", 132, 4, signed=True),
        _r("Velocity_Trajectory", 136, 4, signed=True),
        _r("Position_Trajectory", 140, 4, signed=True),
        _r("Present_Input_Voltage", 144, 2, 120),
        _r("Present_Temperature", 146, 1, 35),
        *_indirect(),
    ),
)

OPERATING_MODES = {0: "current", 1: "velocity", 3: "position", 4: "extended position",
                   5: "current-based position", 16: "PWM"}

# Hardware Error Status / Shutdown bits.
HW_INPUT_VOLTAGE, HW_OVERHEATING, HW_ENCODER, HW_ELECTRICAL_SHOCK, HW_OVERLOAD = 0x01, 0x04, 0x08, 0x10, 0x20
HW_ERROR_NAMES = {HW_INPUT_VOLTAGE: "input voltage", HW_OVERHEATING: "overheating", HW_ENCODER: "motor encoder",
                  HW_ELECTRICAL_SHOCK: "electrical shock", HW_OVERLOAD: "overload"}

# Drive Mode bits.
DRIVE_REVERSE, DRIVE_TIME_BASED, DRIVE_TORQUE_ON_BY_GOAL = 0x01, 0x04, 0x08

# Units.
VELOCITY_UNIT_RPM = 0.229
ACCELERATION_UNIT_RPM2 = 214.577
CURRENT_UNIT_MA = 2.69
TICKS_PER_REV = 4096


def hardware_error_text(bits: int) -> str:
    names = [name for bit, name in HW_ERROR_NAMES.items() if bits & bit]
    return ", ".join(names) if names else "none"
