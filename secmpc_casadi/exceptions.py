"""Exceptions raised by secmpc-casadi.

Programmer errors (bad shapes, NaN inputs, unknown names, inconsistent options) raise
a subclass of :class:`SecMPCError`. Runtime infeasibility inside a control cycle is
never an exception: it is reported as a status on the result object.
"""


class SecMPCError(Exception):
    """Root of every exception raised by this library."""


class InvalidInputError(SecMPCError, ValueError):
    """An input array or value has the wrong shape, is not finite, or is out of range."""


class InvalidOptionError(SecMPCError, ValueError):
    """An options dataclass was given a value outside its documented range."""


class InvalidFrameError(SecMPCError, KeyError):
    """A frame name does not exist in a kinematic model; the message lists valid names."""

    def __str__(self) -> str:  # KeyError would otherwise repr() the message
        return str(self.args[0]) if self.args else ""


class CodegenError(SecMPCError, RuntimeError):
    """Generating, compiling or loading a C solver failed."""


class UntrustedLibraryError(CodegenError):
    """A cached library fails a check before loading (owner, permissions, SHA-256); the
    message names the file and the reason. The cache rebuilds such a file, never loads it."""


class UnsupportedJointError(SecMPCError, NotImplementedError):
    """A kinematic model contains a joint type the CasADi transcription does not handle."""
