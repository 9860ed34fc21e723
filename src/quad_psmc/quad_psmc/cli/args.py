"""argparse with one-line errors (``prog: error: ...``, exit 2), as every quad_psmc command, and the
options shared by the commands that run on a Dask cluster."""
from __future__ import annotations

import argparse
import sys


class OneLineParser(argparse.ArgumentParser):
    def error(self, message):
        print(f'{self.prog}: error: {message}', file=sys.stderr)
        raise SystemExit(2)


def summary(doc: str) -> str:
    """A module docstring's first paragraph as one line (the ``--help`` description): its first
    line alone stops mid-sentence when the paragraph wraps."""
    para = (doc or '').strip().split('\n\n')[0]
    return ' '.join(para.split()).replace('``', '')


def add_cluster_options(ap: argparse.ArgumentParser) -> None:
    """``--scheduler``, ``--tls-ca``, ``--tls-cert``, ``--tls-key`` and ``--insecure``: how a
    command that runs on the campaign engine reaches an existing Dask cluster (read them back
    with :func:`cluster_options`)."""
    g = ap.add_argument_group('an existing Dask cluster (default: a local one on 127.0.0.1)')
    g.add_argument('--scheduler', metavar='ADDRESS',
                   help='its scheduler: tls://HOST:PORT with the three --tls-* files, or tcp://127.0.0.1:PORT on '
                        'this machine (plain tcp:// to another machine is refused: see --insecure)')
    g.add_argument('--tls-ca', metavar='FILE', help="the cluster's CA certificate (PEM)")
    g.add_argument('--tls-cert', metavar='FILE', help="this client's certificate, signed by that CA (PEM)")
    g.add_argument('--tls-key', metavar='FILE', help="this client's private key (PEM)")
    g.add_argument('--insecure', action='store_true',
                   help='allow a plain tcp:// scheduler on another machine: anyone who can reach its port can run '
                        'code on every worker')


def cluster_options(args: argparse.Namespace) -> dict:
    """``{'scheduler', 'tls', 'insecure'}`` for ``campaign.engine.Options`` (or a config that
    passes them on), checked before any connection: raises ``SecurityError`` (a CampaignError)
    with a one-line reason for an address or TLS setting the cluster rule refuses."""
    from quad_psmc.campaign import security  # only when a command has cluster options (others stay light)
    tls = security.tls_files(args.tls_ca, args.tls_cert, args.tls_key)
    if args.scheduler is None:
        if tls is not None or args.insecure:
            raise security.SecurityError('--tls-* and --insecure only apply with --scheduler')
        return {'scheduler': None, 'tls': None, 'insecure': False}
    security.client_security(args.scheduler, tls, args.insecure)     # refuses what connect() would refuse, now
    return {'scheduler': security.scheduler_address(args.scheduler), 'tls': tls, 'insecure': args.insecure}
