"""The Zenoh↔asyncio runtime: config, the bridge node and the service lifecycle."""
