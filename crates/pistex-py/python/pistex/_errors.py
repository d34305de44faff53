"""The exceptions pistex raises.

Every error of the library is a :class:`pistex.Error`, carrying the library's one-line message
(which names the file or the parameter and the problem): :class:`InputError` (also a
``ValueError``) for bad input, :class:`FileError` (also an ``OSError``, with ``errno`` and
``filename``) for files that cannot be read or written.
"""


class Error(Exception):
    """Base class of every pistex error."""


class InputError(Error, ValueError):
    """Bad input: an image that does not decode, an invalid model, a parameter out of range."""


class FileError(Error, OSError):
    """A file that cannot be read or written; ``errno`` (None when the OS gave none) and
    ``filename`` are set, and ``str()`` is the library's message, which names the file."""

    def __init__(self, message, errno=None, filename=None):
        super().__init__(message)
        self.errno = errno
        self.filename = filename

    def __str__(self):
        return self.args[0]
