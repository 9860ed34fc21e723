"""``ros2 run quad_psmc bag-recover BAG``: close a bag whose recorder never did.

The counterpart of ``ros2 bag reindex``: every MCAP file of the bag (a bag directory, a run folder
or one ``.mcap`` file) that has no footer gets one, after a partly written last record is cut
off: DataEnd with the data-section CRC, a summary rebuilt from the intact chunks (schemas,
channels, statistics, chunk and metadata indexes) with its CRC. ``metadata.yaml`` (version 9) is
then rewritten from the files themselves. A closed, intact file is left as it is; a file whose data
is damaged is not touched (exit 1: ``analyze --salvage`` reads its intact part). No ROS.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_psmc.io.bag_repair import recover, storage_files
from quad_psmc.io.mcap_scan import McapError


def _bag(path: Path) -> Path:
    if path.is_dir() and not storage_files(path) and (path / 'bag').is_dir():
        return path / 'bag'   # a run folder of run_scenario.sh
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='bag-recover', description=__doc__.split('\n')[0].strip('`'))
    ap.add_argument('bag', help='bag directory, run folder or .mcap file')
    args = ap.parse_args(argv)
    bag = _bag(Path(args.bag))
    if not bag.exists():
        print(f'bag-recover: error: {bag}: no such bag', file=sys.stderr)
        return 1
    try:
        for line in recover(bag):
            print(line)
    except McapError as exc:
        print(f'bag-recover: error: {exc}', file=sys.stderr)
        return 1
    except OSError as exc:
        print(f'bag-recover: error: {getattr(exc, "filename", None) or bag}: {exc.strerror or exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
