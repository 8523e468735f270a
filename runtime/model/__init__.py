"""The Knowledge: the architecture model and the one function that changes it.

Pure. May import: :mod:`arcus.runtime.messages`, :mod:`arcus.runtime.domain` and the shared modules at the top of
``runtime/``.
"""
