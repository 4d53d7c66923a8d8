"""Grasp files read without running code: .npy, .npz and bare pickles through an unpickler that
admits only what these formats hold.

    load(file) -> object    an .npy's array, an .npz's {name: array}, or a pickle's object

DexGraspBench and DexGraspNet store dicts and lists in .npy files as pickled object arrays, and
`numpy.load(allow_pickle=True)` calls whatever a pickle names. Here a pickle may build only
dicts, lists, tuples, sets, strings, bytes, numbers, None, and numpy arrays, dtypes and scalars
(the globals numpy's own pickles name, ALLOWED). Any other global is refused before it is
imported, so the function it names never runs: UnsafeFileError (an InputError) naming the file
and the global.
"""

from __future__ import annotations

import pickle
import zipfile

import numpy as np
from numpy.lib import format as npy_format

from mjxgrasp.errors import InputError

# (module, name) a pickle of the grasp layouts may name: numpy's array, dtype and scalar
# reconstructors under numpy 1's (numpy.core) and numpy 2's (numpy._core) module names, and the
# builtin containers a protocol-0/1/2 pickle names instead of its opcodes.
_NUMPY = ("numpy.core.multiarray", "numpy._core.multiarray")
ALLOWED = frozenset(
    {(m, n) for m in _NUMPY for n in ("_reconstruct", "scalar")}
    | {("numpy", "ndarray"), ("numpy", "dtype"), ("collections", "OrderedDict"),
       ("_codecs", "encode")}
    | {(m, n) for m in ("builtins", "__builtin__")  # Python 2's name in protocols 0-2
       for n in ("dict", "list", "tuple", "set", "frozenset", "complex", "bytearray")})


class UnsafeFileError(InputError):
    """A grasp file's pickle names a global outside ALLOWED (it would run code on load)."""


class _Unpickler(pickle.Unpickler):
    def __init__(self, fp, file: str):
        super().__init__(fp, encoding="latin1")  # numpy's choice for Python 2 pickles
        self._file = file

    def find_class(self, module: str, name: str):
        if (module, name) not in ALLOWED:
            raise UnsafeFileError(
                f"{self._file}: refused to unpickle {module}.{name}: grasp files may hold only "
                "dicts, lists, strings, numbers and numpy arrays; a pickle naming any other "
                "type or function could run code when loaded")
        if module in _NUMPY and hasattr(np, "_core"):
            module = "numpy._core.multiarray"  # numpy 2's name; numpy.core warns on import
        return super().find_class(module, name)


def _read_npy(fp, file: str):
    """The array of an .npy stream: numeric arrays by numpy (allow_pickle=False), object arrays
    by the restricted unpickler (numpy writes them as one pickled ndarray after the header)."""
    version = npy_format.read_magic(fp)
    if version == (1, 0):
        _, _, dtype = npy_format.read_array_header_1_0(fp)
    elif version == (2, 0):
        _, _, dtype = npy_format.read_array_header_2_0(fp)
    else:
        raise InputError(f"{file}: .npy format version {version} is not read here (1.0, 2.0)")
    if not dtype.hasobject:
        fp.seek(0)
        return npy_format.read_array(fp, allow_pickle=False)
    return _Unpickler(fp, file).load()


def load(file: str):
    """What `numpy.load(file, allow_pickle=True)` returns (an .npz read into a dict of arrays),
    with every pickle read by the restricted unpickler. UnsafeFileError if a pickle names a
    global outside ALLOWED; InputError if the file is no .npy, .npz or pickle."""
    try:
        with open(file, "rb") as fp:
            head = fp.read(len(npy_format.MAGIC_PREFIX))
            fp.seek(0)
            if head.startswith(b"PK\x03\x04") or head.startswith(b"PK\x05\x06"):
                with zipfile.ZipFile(fp) as z:
                    return {n.removesuffix(".npy"): _read_npy(z.open(n), f"{file}:{n}")
                            for n in z.namelist()}
            if head == npy_format.MAGIC_PREFIX:
                return _read_npy(fp, file)
            return _Unpickler(fp, file).load()
    except InputError:
        raise
    except Exception as e:  # a corrupt file raises anything from OSError to an UnpicklingError
        raise InputError(f"{file}: not a readable .npy/.npz file ({type(e).__name__}: {e})"
                         ) from None
