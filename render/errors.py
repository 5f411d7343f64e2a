"""The one error type of render's checks: a frame, size, path or rate outside what is allowed."""


class RenderError(ValueError):
    """A frame, size, file name or frame rate that render cannot use; the message says what is allowed."""
