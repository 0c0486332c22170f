"""robotd's error family: what the CLI reports in one line, and with which exit code.

Anything that is not one of these (nor a driver's :class:`drivers.errors.DriverError`,
nor a world file's :class:`sim_backend.world.WorldError`) is a bug: the CLI lets it
print its traceback. Each class keeps ``ValueError`` as a base where it always had
it, so existing callers that catch ``ValueError`` are not broken.

    RobotdError
    ├── UsageError         a bad option or value (exit 2)
    │   ├── ConfigError    a configuration key: names the table and key
    │   └── CommandError   a command payload: names the field (a reply on the bus)
    ├── RecordingError     an MCAP recording cannot be read, replayed or written (exit 2)
    │   └── Divergence     replay gave another wheel command than the recording
    └── ModelFileError     a saved model cannot be loaded (exit 1)
"""

from __future__ import annotations


class RobotdError(Exception):
    """The base of every error robotd reports without a traceback."""

    exit_code = 1


class UsageError(RobotdError, ValueError):
    """A bad option or value given by the user (exit 2, like argparse's own errors)."""

    exit_code = 2


class RecordingError(RobotdError, ValueError):
    """A recording that cannot be read, replayed or written; the message names the file. Exit 2: the file
    given was not a usable recording (``robotd replay`` reports a divergence itself, with exit 1)."""

    exit_code = 2
