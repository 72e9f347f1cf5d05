"""Message contracts: typed wire messages, the msgpack codec and the key registry.

Every message that crosses a process boundary is one class in :mod:`.messages`; every
key expression is one :class:`.registry.Channel` in :mod:`.registry`. Services hold no
key strings of their own.
"""

from hsgnav.contracts.codec import ContractError, decode, encode
from hsgnav.contracts.registry import CHANNELS, Channel, channel

__all__ = ["CHANNELS", "Channel", "ContractError", "channel", "decode", "encode"]
