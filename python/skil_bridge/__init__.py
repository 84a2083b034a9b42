"""skil_bridge: the Python half of SKIL's gRPC bridge.

- ``skil_bridge.server``: serve any gymnasium env to skil over ``EnvService``
  (``EnvServer``, ``serve``).
- ``skil_bridge.PolicyClient``: call a policy served by ``skil serve`` over ``PolicyService``.
- ``skil_bridge.envs.reach``: a tiny numpy reach task; ``skil_bridge.metaworld``: MetaWorld.
"""

__version__ = "0.1.0"

from skil_bridge.client import ActInput, Chunk, PolicyClient, PolicyError

__all__ = ["ActInput", "Chunk", "PolicyClient", "PolicyError", "__version__"]
