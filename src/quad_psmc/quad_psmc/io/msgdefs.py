"""The message definitions and type hashes a bag's schemas carry, kept in a file of the cache.

The recorder writes, for every topic, its type's full ``.msg`` definition and its RIHS01 type
hash, both from rosbags' ROS 2 Jazzy type store. Building that store parses every message type it
knows, about 0.1 s of each run's start-up. The answers for the types asked before are kept in
``<cache>/msgdefs-rosbags-<version>.json``; the store is built only for a type not yet in it (and
the file then grows by that type). A new rosbags version starts a new file. The values are the
store's own, so a bag is the same either way (``test_bags.py`` compares them).
"""
from __future__ import annotations

import json
import os
import tempfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from quad_psmc.core.cache import cache_dir


def _rosbags_version() -> str:
    try:
        return version('rosbags')
    except PackageNotFoundError:
        return 'unknown'


class MessageDefinitions:
    """``generate_msgdef`` and ``hash_rihs01`` as rosbags' Jazzy store answers them, from the
    cache file where it holds the type. ``store`` is the store itself (built on first use)."""

    def __init__(self, path: Path | None = None):
        self.path = Path(path) if path is not None else cache_dir() / f'msgdefs-rosbags-{_rosbags_version()}.json'
        self._store = None
        try:
            known = json.loads(self.path.read_text())
            self._known = {str(k): (str(v[0]), str(v[1]), str(v[2])) for k, v in known.items()}
        except (OSError, ValueError, TypeError, IndexError, AttributeError):   # none yet, or damaged
            self._known = {}

    @property
    def store(self):
        """rosbags' ROS 2 Jazzy type store (built on first use)."""
        if self._store is None:
            from rosbags.typesys import Stores, get_typestore
            self._store = get_typestore(Stores.ROS2_JAZZY)
        return self._store

    @property
    def store_built(self) -> bool:
        """Whether this object had to build the store."""
        return self._store is not None

    def _entry(self, msgtype: str) -> tuple[str, str, str]:
        if msgtype not in self._known:
            text, digest = self.store.generate_msgdef(msgtype, ros_version=2)   # raises for an unknown type
            self._known[msgtype] = (text, digest, self.store.hash_rihs01(msgtype))
            self._save()
        return self._known[msgtype]

    def _save(self) -> None:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=self.path.name + '.', dir=self.path.parent)
            with os.fdopen(fd, 'w') as f:
                json.dump({k: list(v) for k, v in sorted(self._known.items())}, f, indent=0)
            os.chmod(tmp, 0o644)          # mkstemp's 0600 would hide it from other users of the cache
            os.replace(tmp, self.path)    # atomic: another process reads the old file or the new one
        except OSError:                   # a read-only or full cache: the store answers next time too
            pass

    def generate_msgdef(self, msgtype: str, ros_version: int = 2) -> tuple[str, str]:
        """(the type's full definition text, its MD5), as the store's ``generate_msgdef``."""
        if ros_version != 2:
            return self.store.generate_msgdef(msgtype, ros_version=ros_version)
        return self._entry(msgtype)[:2]

    def hash_rihs01(self, msgtype: str) -> str:
        """The type's RIHS01 hash, as the store's ``hash_rihs01``."""
        return self._entry(msgtype)[2]


_SHARED: list[MessageDefinitions] = []


def shared() -> MessageDefinitions:
    """One ``MessageDefinitions`` per process (the graph runner reads the file before it forks
    the recorder, which then finds it read)."""
    if not _SHARED:
        _SHARED.append(MessageDefinitions())
    return _SHARED[0]
