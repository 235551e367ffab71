"""The project's exceptions: one small hierarchy, built on Python's own.

Every failure that crosses a module boundary is one of these, so that callers
(the CLI above all) can tell bad input from a run that failed without parsing
messages, and so that foreign status codes (FMI, MuJoCo) stop at the boundary
where they are raised.

``CosimError``
    ``InputError`` (also a ``ValueError``): the caller asked for something
    invalid: a pose out of reach, an unknown leg, a bad scenario key. The CLI
    exits with status 2.

        ``UnreachablePoseError``: a platform position no leg chain can reach.
        ``ScenarioError``: a scenario or sweep file that does not validate.
        ``WiringError``: a system whose connections or rates do not fit.
        ``BadFMUError``: an FMU file that cannot be used (missing, corrupt,
        model exchange only, no binary for this platform, refused to load).
        ``FMUSetupError``: an FMU refused its parameters when it was set up.

    ``RunError`` (also a ``RuntimeError``): something failed while running.
    The CLI exits with status 1.

        ``FMUError``: an FMU returned an error status, or could not be loaded.
        ``PlantError``: the MuJoCo plant reported a problem.
        ``DivergenceError``: the closed loop left its valid domain.
        ``LogError``: a log could not be read as a quattro-cosim log.

Messages are one line and name the problem and what would be valid.
"""
from __future__ import annotations


class CosimError(Exception):
    """Base class of every error raised on purpose by this project."""

    exit_status = 1


class InputError(CosimError, ValueError):
    """Invalid input from the caller (exit status 2)."""

    exit_status = 2


class UnreachablePoseError(InputError):
    """A platform position outside the reach of at least one leg."""


class ScenarioError(InputError):
    """A scenario or sweep description that does not validate."""


class WiringError(InputError):
    """A system whose connections, names or rates are inconsistent."""


class BadFMUError(InputError):
    """An FMU file that cannot be used here."""


class FMUSetupError(InputError):
    """An FMU refused the parameters or start values it was given (its log says why)."""


class RunError(CosimError, RuntimeError):
    """A failure while running (exit status 1)."""

    exit_status = 1


class FMUError(RunError):
    """An FMU could not be loaded, or returned an error status."""


class PlantError(RunError):
    """The MuJoCo plant reported a problem (warnings, instability)."""


class DivergenceError(RunError):
    """The closed loop left its valid domain (NaN, workspace, constraints)."""


class LogError(RunError):
    """A file is not a readable quattro-cosim log."""
