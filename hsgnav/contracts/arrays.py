"""N-dimensional arrays on the wire: raw bytes plus dtype and shape.

The bytes are little-endian and C-ordered, so any msgpack reader in any language can
rebuild the array without numpy's pickle format.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

#: dtypes allowed on the wire (explicitly little-endian).
WIRE_DTYPES = ("uint8", "uint16", "int16", "int32", "int64", "float32", "float64", "bool")


class NDArray(msgspec.Struct, frozen=True):
    """A numpy array as ``dtype`` + ``shape`` + ``data`` (C order, little-endian)."""

    dtype: str
    shape: list[int]
    data: bytes

    @classmethod
    def from_numpy(cls, array: np.ndarray) -> NDArray:
        name = array.dtype.name
        if name not in WIRE_DTYPES:
            raise ValueError(f"dtype {name} is not a wire dtype ({', '.join(WIRE_DTYPES)})")
        le = np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("<"))
        return cls(dtype=name, shape=list(array.shape), data=le.tobytes())

    def validate(self, field: str = "") -> None:
        """Raise ``ValueError`` naming ``field`` if dtype, shape and data disagree."""
        where = f"{field}: " if field else ""
        if self.dtype not in WIRE_DTYPES:
            raise ValueError(f"{where}dtype '{self.dtype}' is not one of {WIRE_DTYPES}")
        if any(d < 0 for d in self.shape):
            raise ValueError(f"{where}negative dimension in shape {self.shape}")
        expected = math.prod(self.shape) * np.dtype(self.dtype).itemsize
        if expected != len(self.data):
            raise ValueError(f"{where}shape {self.shape} of {self.dtype} needs {expected} "
                             f"bytes, got {len(self.data)}")

    def to_numpy(self) -> np.ndarray:
        """A read-only view on the bytes (no copy)."""
        self.validate()
        dtype = np.dtype(self.dtype).newbyteorder("<")
        return np.frombuffer(self.data, dtype=dtype).reshape(self.shape)
