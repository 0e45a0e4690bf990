"""Errors of FMU export and import."""
from __future__ import annotations

from ..engine.errors import CoordsimError, ParameterError

FMI_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


def status_name(status: int, fmi_version: str = "2.0") -> str:
    """``fmi2Error`` / ``fmi3Error`` style name of an FMI status code."""
    prefix = "fmi3" if str(fmi_version).startswith("3") else "fmi2"
    return prefix + FMI_STATUS.get(status, f"Status{status}")


class FmuError(CoordsimError, RuntimeError):
    """An FMU could not be built, opened or run.

    ``file`` is the FMU (or build artefact) concerned, ``function`` the FMI function that
    failed (if any) and ``status`` its name (e.g. ``"fmi2Error"``); all are in the message.
    """

    def __init__(self, message: str, file: str | None = None, function: str | None = None,
                 status: str | None = None):
        self.file, self.function, self.status = file, function, status
        super().__init__(message)


class FmuArchiveError(FmuError, ParameterError):
    """An FMU archive given as a block parameter is unsafe, broken or unsupported.

    Also a :class:`ParameterError` (for parameter ``param``) so diagram loaders locate it.
    """

    def __init__(self, message: str, file: str | None = None, param: str = "path"):
        self.file, self.function, self.status = file, None, None
        self.param = param
        Exception.__init__(self, message)


class FmuNotExportable(FmuError):
    """The block or sub-diagram asked for cannot be exported (continuous, noisy, plain Python,
    no sample time, ...): an invalid request rather than a failed build."""
