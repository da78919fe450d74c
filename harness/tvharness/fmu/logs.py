"""The FMU's log messages, per instance.

fmpy's logger proxy formats the variadic C call, then calls one process-wide Python
function, which routes each message by the instance's ``componentEnvironment`` to the
:class:`LogSink` of the instance that owns it (a message of an fmpy instance of someone
else is printed as fmpy prints it).
"""
from __future__ import annotations

import ctypes
import itertools
import threading
from collections import deque

_SINKS: dict[int, deque] = {}
_IDS = itertools.count(1)
_LOCK = threading.Lock()
_LOGGER = None


def _route(env, instance_name, status, category, message) -> None:
    try:
        sink = _SINKS.get(env or 0)
        text = message.decode("utf-8", "replace") if message else ""
        if sink is not None:
            cat = category.decode("utf-8", "replace") if category else ""
            sink.append((int(status), cat, text))
        else:  # an fmpy instance of someone else: as fmpy does
            from fmpy.fmi1 import printLogMessage
            printLogMessage(env, instance_name, status, category, message)
    except Exception:  # noqa: BLE001 - never raise into the FMU
        pass


class LogSink:
    """The last ``maxlen`` messages of one instance, ``(status, category, text)`` each, and
    the ``fmi2CallbackFunctions`` whose logger writes them here (:attr:`callbacks`; pass
    ``ctypes.addressof(sink.callbacks)`` to fmi2Instantiate). :meth:`close` unregisters."""

    def __init__(self, maxlen: int = 50):
        self.id = next(_IDS)
        self.messages: deque = deque(maxlen=maxlen)
        _SINKS[self.id] = self.messages
        self.callbacks = _callbacks(self.id)

    def texts(self) -> list[str]:
        """The messages as text: ``[category] text``."""
        return [f"[{cat}] {text}" if cat else text for _, cat, text in self.messages]

    def clear(self) -> None:
        self.messages.clear()

    def close(self) -> None:
        _SINKS.pop(self.id, None)


def _callbacks(sink_id: int):
    """A fmi2CallbackFunctions struct whose logger routes to sink ``sink_id``."""
    global _LOGGER
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    with _LOCK:
        if _LOGGER is None:
            _LOGGER = fmi2CallbackLoggerTYPE(_route)
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    cb.componentEnvironment = sink_id
    addLoggerProxy(ctypes.byref(cb))
    return cb
