"""``SerialArm``: an arm behind a serial line speaking manip's protocol (docs/protocol.md):
the line is a :class:`~manip.arm.link.SerialLink` (replies, timeouts, retries), what the
frames mean :class:`ProtocolArm`'s."""

from __future__ import annotations

from manip.arm import protocol as P
from manip.arm.base import KEEP_GAINS, KEEP_HOLD_MODEL, Clock
from manip.arm.link import SerialLink
from manip.arm.protocol_arm import MIN_BUFFER_CAPACITY, ProtocolArm
from manip.constants import BAUD_RATE
from manip.model.dynamics.gravity import GravityModel
from manip.model.params import RobotParams, load_params

__all__ = ["SerialArm", "MIN_BUFFER_CAPACITY"]


class SerialArm(ProtocolArm):
    def __init__(
        self,
        port: str,
        params: RobotParams | None = None,
        timeout: float = 0.05,
        retries: int = 3,
        baudrate: int = BAUD_RATE,
        hold_model: GravityModel | None | str = KEEP_HOLD_MODEL,
        gains=KEEP_GAINS,
        measured_on: dict | None = None,
    ):
        """``hold_model``, ``gains``: what the device is to hold and run with; ``measured_on``:
        the device an arm profile was measured on (:class:`ProtocolArm`)."""
        super().__init__(params or load_params("manip3"), hold_model=hold_model, gains=gains, measured_on=measured_on)
        self.port_name = port
        self.link = SerialLink(port, timeout, retries, baudrate)
        self.clock = Clock()

    @property
    def description(self) -> str:
        return f"serial arm on {self.port_name}"

    @property
    def where(self) -> str:
        return self.port_name

    # ------------------------------------------------------------------ link

    def connect(self) -> None:
        self.link.open()
        try:
            self._handshake()
        except BaseException:
            self.link.close()  # nothing half-open: a refused or broken device leaves the port free
            raise

    def close(self) -> None:
        if not self.link.is_open:
            return
        self.park()
        self.link.close()

    def _exchange(self, message: P.Message) -> P.Message:
        return self.link.exchange(message)
