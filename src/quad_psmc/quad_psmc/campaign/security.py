"""Who may use a Dask cluster: the address check and the TLS credentials of a client. No ROS.

A Dask scheduler runs whatever its clients submit, so a scheduler that any machine on the network
can reach over plain ``tcp://`` lets anyone who reaches its port run code on every worker. The
rule, decided from the address alone before any connection is opened:

- ``tls://HOST:PORT`` is always accepted; the client presents a certificate (``--tls-ca``,
  ``--tls-cert``, ``--tls-key``, or Dask's own ``distributed.comm.tls`` configuration) and the
  scheduler accepts only clients and workers whose certificate its CA signed (Dask's TLS is mutual).
- ``tcp://`` is accepted only on this machine's loopback: ``127.0.0.0/8``, ``::1`` (also written
  ``[::1]`` or ``::ffff:127.x.y.z``) and the name ``localhost``. Any other host name, ``0.0.0.0``
  (every interface, not an address of one machine) and every other address is refused unless the
  user passes ``--insecure``. Names are never resolved: what a name resolves to can change.
"""
from __future__ import annotations

import ipaddress
import os
import re
from dataclasses import dataclass

from quad_psmc.campaign.spec import CampaignError

SCHEMES = ('tcp', 'tls')
_ADDRESS = re.compile(r'(?:(tcp|tls)://)?(\[[0-9a-fA-F:.]+\]|[\w.-]+):(\d{1,5})')
HOW = ('use tls://HOST:PORT with --tls-ca, --tls-cert and --tls-key (docs/campaigns.md shows how to make them), '
       'or --insecure on a network where everyone may run code on the workers')


class SecurityError(CampaignError):
    """A scheduler address or TLS setting refused before any connection (one line)."""


@dataclass(frozen=True)
class TLSFiles:
    """A client's TLS credentials: the cluster's CA certificate, the client's certificate and key."""
    ca: str
    cert: str
    key: str


def split_address(text: str) -> tuple[str, str, int]:
    """(scheme, host, port) of ``[tcp|tls://]HOST:PORT``; the scheme defaults to ``tcp``, an IPv6
    host keeps its brackets. Raises SecurityError on anything else."""
    m = _ADDRESS.fullmatch(text.strip())
    if not m or not 0 < int(m.group(3)) < 65536:
        raise SecurityError(f"--scheduler '{text}': expected tls://HOST:PORT (or tcp://127.0.0.1:PORT on this machine)")
    return m.group(1) or 'tcp', m.group(2), int(m.group(3))


def scheduler_address(text: str) -> str:
    """``text`` as a full Dask address, ``scheme://host:port``."""
    scheme, host, port = split_address(text)
    return f'{scheme}://{host}:{port}'


def is_loopback(host: str) -> bool:
    """True when ``host`` (as written in an address, IPv6 in brackets or not) names this machine's
    loopback interface without a name look-up: 127.0.0.0/8, ::1, ::ffff:127.x.y.z or ``localhost``."""
    h = host.strip()
    if h.startswith('[') and h.endswith(']'):
        h = h[1:-1]
    if h.lower() == 'localhost':
        return True
    try:
        ip = ipaddress.ip_address(h)
    except ValueError:
        return False            # any other name: what it resolves to is not known from the address
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return ip.is_loopback


def check_access(text: str, tls: TLSFiles | None = None, insecure: bool = False) -> str:
    """The scheduler address ``text`` (normalised) if a client may use it with these settings;
    SecurityError with the reason and the way out otherwise. Opens no connection."""
    scheme, host, _ = split_address(text)
    addr = scheduler_address(text)
    if scheme == 'tcp' and tls is not None:
        raise SecurityError(f'--scheduler {addr}: --tls-* files were given for a plain tcp:// address; '
                            f'write tls://{addr[len("tcp://"):]}')
    if scheme == 'tcp' and not insecure and not is_loopback(host):
        raise SecurityError(f'--scheduler {addr} refused: over plain tcp:// anyone who can reach that port can run '
                            f'code on every worker; {HOW}')
    if tls is not None:
        for flag, path in (('--tls-ca', tls.ca), ('--tls-cert', tls.cert), ('--tls-key', tls.key)):
            if not os.path.isfile(path) or not os.access(path, os.R_OK):
                raise SecurityError(f"{flag} '{path}': no such readable file")
    return addr


def tls_files(ca: str | None, cert: str | None, key: str | None) -> TLSFiles | None:
    """The three ``--tls-*`` options as TLSFiles (None when none is given); all three or none."""
    given = {'--tls-ca': ca, '--tls-cert': cert, '--tls-key': key}
    if not any(given.values()):
        return None
    missing = [flag for flag, v in given.items() if not v]
    if missing:
        raise SecurityError(f"{', '.join(missing)} missing: TLS needs --tls-ca, --tls-cert and --tls-key together")
    return TLSFiles(ca, cert, key)


def client_security(address: str, tls: TLSFiles | None = None, insecure: bool = False):
    """The ``distributed.Security`` of a client of ``address`` (None for a plain tcp:// one),
    after :func:`check_access`. A tls:// address without files uses Dask's own configuration
    (``distributed.comm.tls.ca-file``, ``.client.cert``, ``.client.key``) and is refused when
    that has no CA and certificate."""
    addr = check_access(address, tls, insecure)
    if not addr.startswith('tls://'):
        return None
    from distributed import Security
    if tls is not None:
        return Security(tls_ca_file=tls.ca, tls_client_cert=tls.cert, tls_client_key=tls.key,
                        require_encryption=True)
    sec = Security()
    if not sec.tls_ca_file or not sec.tls_client_cert:
        raise SecurityError(f'--scheduler {addr}: TLS needs --tls-ca, --tls-cert and --tls-key (or Dask\'s '
                            'distributed.comm.tls.ca-file and distributed.comm.tls.client.cert configuration)')
    return sec


__all__ = ['HOW', 'SCHEMES', 'SecurityError', 'TLSFiles', 'check_access', 'client_security', 'is_loopback',
           'scheduler_address', 'split_address', 'tls_files']
