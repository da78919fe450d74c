"""One FMU file: the path checked, the description read once, the archive extracted once,
each binary loaded once with the ctypes signatures of the FMI 2.0 functions the harness
calls. Its instances (:class:`~tvharness.fmu.cosim.FmuRunner`, :class:`~tvharness.fmu.me.MeModel`)
share all of it.
"""
from __future__ import annotations

import ctypes
from pathlib import Path

from .. import scratch

from .variables import BadFmuError, Description, describe

#: fmi2Status values
OK, WARNING, DISCARD, ERROR, FATAL = range(5)

_V, _D, _I, _S = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_size_t
_ARR = [_V, _V, _S, _V]
#: ctypes signatures of the FMI 2.0 functions every instance calls
COMMON = {
    "fmi2Instantiate": ([ctypes.c_char_p, _I, ctypes.c_char_p, ctypes.c_char_p, _V, _I, _I], _V),
    "fmi2FreeInstance": ([_V], None),
    "fmi2SetDebugLogging": ([_V, _I, _S, _V], _I),
    "fmi2SetupExperiment": ([_V, _I, _D, _D, _I, _D], _I),
    "fmi2EnterInitializationMode": ([_V], _I),
    "fmi2ExitInitializationMode": ([_V], _I),
    "fmi2Terminate": ([_V], _I),
    "fmi2Reset": ([_V], _I),
    "fmi2SetReal": (_ARR, _I),
    "fmi2GetReal": (_ARR, _I),
    "fmi2SetInteger": (_ARR, _I),
    "fmi2GetInteger": (_ARR, _I),
    "fmi2SetBoolean": (_ARR, _I),
    "fmi2GetBoolean": (_ARR, _I),
}
#: ... of Co-Simulation
COSIM = {"fmi2DoStep": ([_V, _D, _D, _I], _I)}
#: ... of Model Exchange
MODEL_EXCHANGE = {
    "fmi2EnterEventMode": ([_V], _I),
    "fmi2NewDiscreteStates": ([_V, _V], _I),
    "fmi2EnterContinuousTimeMode": ([_V], _I),
    "fmi2SetTime": ([_V, _D], _I),
    "fmi2SetContinuousStates": ([_V, _V, _S], _I),
    "fmi2GetContinuousStates": ([_V, _V, _S], _I),
    "fmi2GetDerivatives": ([_V, _V, _S], _I),
    "fmi2GetDirectionalDerivative": ([_V, _V, _S, _V, _S, _V, _V], _I),
}


class Library:
    """One loaded binary of the FMU (fmpy finds it for the platform and loads it): ``fn``
    maps each FMI function it exports to a ctypes function with its signature (new
    function objects: fmpy's own prototypes stay as they are); ``missing`` lists the
    functions of ``COMMON``/``COSIM``/``MODEL_EXCHANGE`` it does not export."""

    def __init__(self, loader):
        self.loader = loader
        self.fn: dict = {}
        self.missing: list[str] = []
        for name, (args, res) in {**COMMON, **COSIM, **MODEL_EXCHANGE}.items():
            try:
                f = loader.dll[name]
            except AttributeError:
                self.missing.append(name)
                continue
            f.argtypes, f.restype = args, res
            self.fn[name] = f

    def close(self) -> None:
        try:
            self.loader.freeLibrary()
        except Exception:  # noqa: BLE001
            pass


class FmuFile:
    """One FMU file (see the module doc; :class:`tvharness.fmu.Fmu` adds its instances).
    ``FileNotFoundError`` when there is no such file, :class:`BadFmuError` when it is not
    a readable FMU.

    ``unzip_dir``: extract into this (empty or absent) folder instead of a private
    temporary one; it is removed by :meth:`close` either way, unless ``extracted``: then
    ``unzip_dir`` already holds the extracted FMU (shared with other processes, read only)
    and is left as it is. ``description``: the FMU's :class:`Description`, to skip reading
    it again (a worker process gets it from its parent). The archive is extracted when the
    first instance needs it, once; :meth:`close` frees the binaries (after the instances)
    and removes the extraction. Use as a context manager.
    """

    def __init__(self, path, unzip_dir=None, extracted: bool = False, description: Description | None = None):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"FMU not found: {self.path}")
        if extracted and unzip_dir is None:
            raise ValueError("extracted=True needs the unzip_dir")
        self.description = describe(self.path) if description is None else description
        self._unzip = None if unzip_dir is None else str(unzip_dir)
        self._own_unzip = not extracted
        self._extracted = extracted
        self._libraries: dict[str, Library] = {}

    # -- what the FMU declares ---------------------------------------------------
    @property
    def md(self):
        """fmpy's ``ModelDescription``."""
        return self.description.md

    @property
    def variables(self) -> dict:
        return self.description.variables

    @property
    def guid(self) -> str:
        return self.description.guid

    def log_categories(self):
        """The FMU's ``logStatus*`` categories as a ``char*`` array (None without any):
        what every instance switches on, so that its errors and warnings are logged."""
        cats = [c.name for c in (self.md.logCategories or []) if c.name.startswith("logStatus")]
        return (ctypes.c_char_p * len(cats))(*(c.encode() for c in cats)) if cats else None

    # -- the archive and the binaries ----------------------------------------------
    @property
    def unzip_dir(self) -> str:
        """The folder of the extracted FMU (extracted on first use)."""
        if not self._extracted:
            from fmpy import extract

            if self._unzip is None:  # this process's scratch space: a kill -9 leaves it to the next run
                self._unzip = str(scratch.folder("fmu"))
            extract(str(self.path), unzipdir=self._unzip)
            self._extracted = True
        return self._unzip

    def resource_uri(self) -> bytes:
        return Path(self.unzip_dir, "resources").absolute().as_uri().encode()

    def library(self, interface: str) -> Library:
        """The binary of ``interface`` ("cs" or "me"), loaded once; :class:`BadFmuError`
        when the FMU has no such interface or its binary cannot be loaded here."""
        decl = self.md.coSimulation if interface == "cs" else self.md.modelExchange
        if decl is None:
            raise BadFmuError(f"{self.path}: not a {'co-simulation' if interface == 'cs' else 'model exchange'} FMU")
        mid = decl.modelIdentifier
        lib = self._libraries.get(mid)
        if lib is None:
            from fmpy.fmi2 import FMU2Model, FMU2Slave

            cls = FMU2Slave if interface == "cs" else FMU2Model
            unzip = self.unzip_dir
            missing = self.missing_binary(unzip, mid)
            if missing:
                raise BadFmuError(f"{self.path}: cannot load its binary ({missing})")
            try:
                loader = cls(guid=self.guid, unzipDirectory=unzip, modelIdentifier=mid, instanceName="tvharness")
            except Exception as e:  # noqa: BLE001 - no binary for this platform, missing symbols
                raise BadFmuError(f"{self.path}: cannot load its binary ({e})") from None
            lib = self._libraries[mid] = Library(loader)
        return lib

    @staticmethod
    def missing_binary(unzip: str, mid: str) -> str:
        """Why the extracted FMU has no binary for this platform ("" when it has one): which
        file is missing and the platforms it has."""
        from fmpy import platform, sharedLibraryExtension

        rel = f"binaries/{platform}/{mid}{sharedLibraryExtension}"
        if Path(unzip, rel).is_file():
            return ""
        try:
            have = sorted(p.name for p in Path(unzip, "binaries").iterdir() if p.is_dir())
        except OSError:
            have = []
        return (f"it has no binary for this platform, {platform}: no {rel} in the archive; its binaries: "
                f"{', '.join(have) or 'none'}")

    def close(self) -> None:
        for lib in self._libraries.values():
            lib.close()
        self._libraries.clear()
        if self._own_unzip and self._unzip is not None:
            scratch.remove(self._unzip)
            self._unzip = None
            self._extracted = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
