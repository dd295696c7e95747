"""The root of ZeroDex's exception tree; each subpackage derives its own error from it."""


class ZeroDexError(Exception):
    """Base of every error ZeroDex raises on purpose: bad input, failed stage, bad answer."""
