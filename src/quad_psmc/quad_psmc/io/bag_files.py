"""Where a bag's storage is: its directory and metadata.yaml, or a lone .mcap/.db3 file (no ROS)."""
from __future__ import annotations

from pathlib import Path

import yaml

from quad_psmc.io.bag_repair import storage_files as mcap_files

MCAP_MAGIC = b'\x89MCAP0\r\n'
SQLITE_MAGIC = b'SQLite format 3\x00'
STORAGE_SUFFIXES = ('.mcap', '.db3')


class BagError(RuntimeError):
    """A bag that cannot be read: one line naming the file, what is wrong and what it costs."""


def resolve(path: Path) -> Path:
    """The bag directory, or a lone storage file."""
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_file():
        if path.suffix in STORAGE_SUFFIXES:
            return path
        if path.name == 'metadata.yaml':
            return path.parent
        raise BagError(f'{path}: unreadable bag: not a rosbag2 directory, .mcap or .db3 file')
    if (path / 'metadata.yaml').is_file():
        return path
    files = [f for f in sorted(path.iterdir()) if f.suffix in STORAGE_SUFFIXES]
    if len(files) == 1:
        return files[0]   # the recorder never wrote metadata.yaml: read the storage file alone
    if not files and (path / 'bag').is_dir():
        return resolve(path / 'bag')   # a run folder: its bag
    if not files:
        raise BagError(f'{path}: unreadable bag: no metadata.yaml and no .mcap/.db3 file in the directory')
    if all(f.suffix == '.mcap' for f in files):
        return path   # the split files of a bag whose recorder never wrote metadata.yaml: all of them
    raise BagError(f'{path}: unreadable bag: no metadata.yaml and {len(files)} storage files '
                   f'({", ".join(f.name for f in files)}); give one of them')


def load_yaml(text: str):
    """YAML text parsed with the C loader where there is one."""
    return yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))


def storage_files(path: Path) -> list[Path]:
    """The storage files of a bag (metadata.yaml's list, else the directory's .mcap/.db3)."""
    if path.is_file():
        return [path]
    files = []
    meta = path / 'metadata.yaml'
    if meta.is_file():
        try:
            info = (load_yaml(meta.read_text()) or {}).get('rosbag2_bagfile_information') or {}
            files = [path / f for f in info.get('relative_file_paths') or []]
        except Exception:  # noqa: BLE001 - diagnosed separately
            files = []
    if files:
        return files
    found = [f for f in sorted(path.iterdir()) if f.suffix in STORAGE_SUFFIXES]
    return mcap_files(path) if found and all(f.suffix == '.mcap' for f in found) else found


def is_mcap(f: Path) -> bool:
    """An .mcap file, or a file that starts with the MCAP magic."""
    if f.suffix == '.mcap':
        return True
    try:
        with f.open('rb') as fh:
            return fh.read(8) == MCAP_MAGIC
    except OSError:
        return False


def closed_expected(target: Path) -> bool:
    """metadata.yaml is written when a bag is closed: its files must have their footers."""
    return (target if target.is_dir() else target.parent).joinpath('metadata.yaml').is_file()
