"""The bus and its adapters: Zenoh, the in-process memory bus, and what every subscriber and secured run uses.

``zenoh_bus.py`` (:class:`ZenohBus`, the only module that imports zenoh) and ``memory_bus.py`` (:class:`MemoryBus`, for
unit tests of one component) implement :class:`arcus.runtime.ports.Bus`; ``zenoh_config.py`` is what a Zenoh session is
told (its settings, the run's access control, the config they make; no zenoh import); ``inbox.py`` hands items from
zenoh's threads to the loop, and its ``Subscription`` is the stream both buses hand a subscriber; ``receive.py`` and
``ratelimit.py`` are every component's subscription loop and its rate-limited rejection log; ``security.py`` and
``authority.py`` are a secured run's credentials, key ownership and certificate authority; ``endpoints.py`` checks the
endpoints a command is given; ``netns.py`` makes two hosts on one machine for what crosses a network (tests,
benchmarks).

May import: :mod:`arcus.runtime.messages` and the shared modules at the top of ``runtime/`` (``ports``, ``errors``,
``settings``, ``clock``, ``logs``). Never the loop, the domain's parts or the robot: it moves messages, whatever
they mean.
"""
