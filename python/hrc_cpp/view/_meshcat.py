"""meshcat, imported once: it imports pyzmq's deprecated ``zmq.eventloop.ioloop``, whose
DeprecationWarning is meshcat's to fix, not ours."""

import warnings

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.animation
    import meshcat.geometry
    import meshcat.servers.zmqserver
    import meshcat.transformations

__all__ = ["meshcat"]
