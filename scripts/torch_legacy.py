"""Read a PyTorch state dict saved in torch's legacy (non-zip) serialization into numpy, without torch.

Layout of such a file: pickle(magic 0x1950a86a20f9469cfc6c), pickle(protocol version), pickle(sys info),
pickle(state dict, tensors as _rebuild_tensor_v2 calls on storages named by persistent ids), pickle(list of
storage keys), then per key: int64 little-endian element count + the raw little-endian elements.
Only the classes a state dict needs are allowed; anything else is refused (no arbitrary code runs).
"""
import collections
import pickle
import struct

import numpy as np

MAGIC = 0x1950A86A20F9469CFC6C
_DTYPES = {
    "FloatStorage": np.float32, "DoubleStorage": np.float64, "HalfStorage": np.float16,
    "LongStorage": np.int64, "IntStorage": np.int32, "ShortStorage": np.int16,
    "CharStorage": np.int8, "ByteStorage": np.uint8, "BoolStorage": np.bool_,
}


class _StorageType:
    def __init__(self, name):
        self.dtype = _DTYPES[name]


def load(path):
    """Return an OrderedDict name -> numpy array (a copy, C order)."""
    with open(path, "rb") as f:
        if pickle.load(f) != MAGIC:
            raise ValueError(f"{path}: not a legacy torch file (bad magic)")
        pickle.load(f)  # protocol version
        pickle.load(f)  # sys info (endianness, type sizes)
        kinds = {}

        class Unpickler(pickle.Unpickler):
            def find_class(self, module, name):
                if (module, name) == ("collections", "OrderedDict"):
                    return collections.OrderedDict
                if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
                    return lambda storage, offset, size, stride, *rest: (storage, offset, tuple(size), tuple(stride))
                if module == "torch" and name in _DTYPES:
                    return _StorageType(name)
                raise pickle.UnpicklingError(f"{path}: refusing to load {module}.{name}")

            def persistent_load(self, pid):
                _tag, storage_type, key, _location, _size, _view = pid
                kinds[key] = storage_type.dtype
                return key

        state = Unpickler(f).load()
        keys = pickle.load(f)
        raw = {}
        for key in keys:
            (count,) = struct.unpack("<q", f.read(8))
            dt = np.dtype(kinds[key]).newbyteorder("<")
            buf = f.read(count * dt.itemsize)
            if len(buf) != count * dt.itemsize:
                raise ValueError(f"{path}: storage {key} truncated")
            raw[key] = np.frombuffer(buf, dtype=dt)
    out = collections.OrderedDict()
    for name, (key, offset, size, stride) in state.items():
        a = raw[key]
        view = np.lib.stride_tricks.as_strided(a[offset:], shape=size, strides=[s * a.itemsize for s in stride])
        out[name] = np.ascontiguousarray(view).astype(a.dtype.newbyteorder("="))
    return out
