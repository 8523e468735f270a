"""Recording runs to MCAP, reading them back, and replaying them onto the bus.

May import: :mod:`arcus.runtime.loop` (regress drives the loop), :mod:`arcus.runtime.messages`,
:mod:`arcus.runtime.domain`, the bus's subscription helpers and the shared modules; ``cli.py`` (``arcus info``,
``cat``, ``layout``) also the command line. Never the composition root: it imports this.
"""
