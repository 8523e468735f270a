"""Pure domain types and file formats: map, configuration options, power models, mission specs.

May import: :mod:`arcus.runtime.errors` only. Everything else reads these.
"""
