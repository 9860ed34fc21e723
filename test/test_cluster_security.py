"""The cluster rule (campaign/security.py): which scheduler addresses a client may use, decided
from the address alone. No test here opens a connection: a non-loopback address must be refused
before one is tried, and connect() is checked with a Dask client that fails the test if built."""
import argparse

import pytest

from quad_psmc.campaign import engine
from quad_psmc.campaign.security import SecurityError, TLSFiles, check_access, client_security, is_loopback, \
    split_address
from quad_psmc.cli.args import add_cluster_options, cluster_options

LOOPBACK = ['127.0.0.1', '127.0.0.2', '127.255.255.254', 'localhost', 'LocalHost', '[::1]',
            '[0:0:0:0:0:0:0:1]', '[::ffff:127.0.0.1]']
NOT_LOOPBACK = ['0.0.0.0', '[::]', '10.0.0.5', '192.168.1.20', '172.16.0.1', '8.8.8.8', '128.0.0.1',
                '[fe80::1]', '[2001:db8::1]', '[::ffff:10.0.0.1]', 'scheduler.example.org', 'node7',
                'localhost.example.org', 'my-localhost', '127.1', '2130706433', '127.0.0.1.nip.io']


@pytest.mark.parametrize('host', LOOPBACK)
def test_loopback_hosts(host):
    assert is_loopback(host)
    assert check_access(f'tcp://{host}:8786') == f'tcp://{host}:8786'
    assert check_access(f'{host}:8786') == f'tcp://{host}:8786'      # no scheme: tcp


@pytest.mark.parametrize('host', NOT_LOOPBACK)
def test_plain_tcp_to_any_other_host_is_refused_with_why_and_how(host):
    assert not is_loopback(host)
    for text in (f'tcp://{host}:8786', f'{host}:8786'):
        with pytest.raises(SecurityError) as e:
            check_access(text)
        msg = str(e.value)
        assert '\n' not in msg and 'refused' in msg and 'run code on every worker' in msg
        assert 'tls://HOST:PORT' in msg and '--tls-ca' in msg and '--insecure' in msg
    assert check_access(f'tcp://{host}:8786', insecure=True) == f'tcp://{host}:8786'
    assert check_access(f'tls://{host}:8786') == f'tls://{host}:8786'


def test_bare_ipv6_hosts():
    assert is_loopback('::1') and is_loopback('::ffff:127.0.0.9') and not is_loopback('::')
    with pytest.raises(SecurityError, match='expected'):   # an IPv6 host in an address needs brackets
        split_address('tcp://::1:8786')


@pytest.mark.parametrize('text', ['nonsense', 'tcp://host', 'tcp://host:0', 'tcp://host:65536', 'udp://h:1',
                                  'tls://h:1:2', 'tcp://[::1:8786', 'http://127.0.0.1:8786', ''])
def test_malformed_addresses(text):
    with pytest.raises(SecurityError, match='expected tls://HOST:PORT'):
        split_address(text)


def test_split_address():
    assert split_address(' tls://[2001:db8::1]:443 ') == ('tls', '[2001:db8::1]', 443)
    assert split_address('h-1.x:8786') == ('tcp', 'h-1.x', 8786)


def test_tls_files_go_with_tls_only_and_must_exist(tmp_path):
    files = [tmp_path / n for n in ('ca.pem', 'c.pem', 'c.key')]
    for f in files:
        f.write_text('x')
    tls = TLSFiles(*map(str, files))
    assert check_access('tls://10.0.0.5:8786', tls) == 'tls://10.0.0.5:8786'
    with pytest.raises(SecurityError, match='write tls://127.0.0.1:8786'):
        check_access('tcp://127.0.0.1:8786', tls)
    with pytest.raises(SecurityError, match="--tls-key '.*nope': no such readable file"):
        check_access('tls://10.0.0.5:8786', TLSFiles(str(files[0]), str(files[1]), str(tmp_path / 'nope')))


def _cli(*argv):
    ap = argparse.ArgumentParser()
    add_cluster_options(ap)
    return cluster_options(ap.parse_args(list(argv)))


def test_the_shared_cluster_options(tmp_path, monkeypatch):
    for n in ('ca', 'c', 'k'):
        (tmp_path / n).write_text('x')
    assert _cli() == {'scheduler': None, 'tls': None, 'insecure': False}
    got = _cli('--scheduler', 'tls://10.0.0.5:8786', '--tls-ca', str(tmp_path / 'ca'), '--tls-cert',
               str(tmp_path / 'c'), '--tls-key', str(tmp_path / 'k'))
    assert got == {'scheduler': 'tls://10.0.0.5:8786', 'insecure': False,
                   'tls': TLSFiles(str(tmp_path / 'ca'), str(tmp_path / 'c'), str(tmp_path / 'k'))}
    assert _cli('--scheduler', '10.0.0.5:8786', '--insecure')['scheduler'] == 'tcp://10.0.0.5:8786'
    with pytest.raises(SecurityError, match='--tls-cert, --tls-key missing'):
        _cli('--scheduler', 'tls://10.0.0.5:8786', '--tls-ca', str(tmp_path / 'ca'))
    with pytest.raises(SecurityError, match='only apply with --scheduler'):
        _cli('--insecure')
    with pytest.raises(SecurityError, match='refused'):
        _cli('--scheduler', 'tcp://10.0.0.5:8786')
    # tls:// without files: Dask's own configuration, refused when it names no CA and certificate
    monkeypatch.delenv('DASK_DISTRIBUTED__COMM__TLS__CA_FILE', raising=False)
    with pytest.raises(SecurityError, match="Dask's distributed.comm.tls.ca-file"):
        _cli('--scheduler', 'tls://10.0.0.5:8786')
    import dask
    with dask.config.set({'distributed.comm.tls.ca-file': str(tmp_path / 'ca'),
                          'distributed.comm.tls.client.cert': str(tmp_path / 'c'),
                          'distributed.comm.tls.client.key': str(tmp_path / 'k')}):
        sec = client_security('tls://10.0.0.5:8786')
        assert sec.tls_ca_file == str(tmp_path / 'ca') and sec.tls_client_cert == str(tmp_path / 'c')


def test_client_security_carries_the_files_and_requires_encryption(tmp_path):
    for n in ('ca', 'c', 'k'):
        (tmp_path / n).write_text('x')
    tls = TLSFiles(str(tmp_path / 'ca'), str(tmp_path / 'c'), str(tmp_path / 'k'))
    sec = client_security('tls://127.0.0.1:8786', tls)
    assert (sec.tls_ca_file, sec.tls_client_cert, sec.tls_client_key) == (tls.ca, tls.cert, tls.key)
    assert sec.require_encryption is True
    assert client_security('tcp://127.0.0.1:8786') is None


def test_connect_refuses_before_any_connection(monkeypatch):
    """engine.connect() with a non-loopback tcp:// address: the refusal comes before a Dask client
    exists (the client here fails the test if it is built)."""
    import distributed

    def no_client(*a, **k):
        raise AssertionError('a connection was tried')
    monkeypatch.setattr(distributed, 'Client', no_client)
    for addr in ('tcp://10.0.0.5:8786', 'tcp://0.0.0.0:8786', 'tcp://[::]:8786', 'tcp://build-host:8786'):
        with pytest.raises(SecurityError, match='refused'):
            engine.connect(engine.Options(scheduler=addr))
    with pytest.raises(AssertionError, match='connection was tried'):       # the patch is in force
        engine.connect(engine.Options(scheduler='tcp://127.0.0.1:8786'))


@pytest.mark.parametrize('prog', ['campaign', 'tune', 'envelope', 'study'])
def test_the_commands_refuse_an_open_cluster_in_one_line(prog, monkeypatch, capsys, tmp_path):
    """``campaign``, ``tune``, ``envelope`` and ``study`` with a plain tcp:// scheduler on another machine: exit 2, one
    line saying why and how, nothing written, no connection tried (run in-process with a Dask
    client that fails the test if built)."""
    import importlib
    import distributed
    monkeypatch.setattr(distributed, 'Client', lambda *a, **k: pytest.fail('a connection was tried'))
    main = importlib.import_module(f'quad_psmc.cli.{prog}').main
    args = {'campaign': ['--scenarios', 'hover', '--modes', 'dsmc'], 'tune': ['dsmc']}.get(prog, [])
    code = main([*args, '--out', str(tmp_path / 'out'), '--scheduler', 'tcp://10.0.0.5:8786'])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f'{prog}: error: --scheduler tcp://10.0.0.5:8786 refused') and '--insecure' in err[0]
    assert not (tmp_path / 'out').exists()
