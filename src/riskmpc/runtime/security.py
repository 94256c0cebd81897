"""Authenticated runs: mutual TLS between every pair of processes, and an access-control list.

With `runtime.tls_dir` set, every process (the world, each agent) links over Zenoh's `tls`
transport with mutual authentication: it presents its own certificate, signed by the run's CA,
and accepts only peers whose certificates that CA signed. The certificate's common name is the
process's identity, `riskmpc-world` or `riskmpc-<agent id>`, and Zenoh's access control (ACL)
binds keys to it on every receiving process: a put from agent X is let in only under
riskmpc/<run>/X/** (its plan, command, heartbeat and, with --odom-from-ros2, its odometry) and
ROS 2's */riskmpc/X/**, one from the world only under riskmpc/<run>/*/odom and ROS 2's odometry
and /tf. Everything else a peer puts is denied (Zenoh's default permission "deny"). Host names
are not verified (`verify_name_on_connect` false): the CA and the common name are the identity,
so the certificates work on any address.

`make_certificates` (the `riskmpc certs` command) writes the CA and one key pair per process:
`ca.pem`, `<name>.pem`, `<name>.key` (0600). Listening off loopback without TLS is refused
unless `runtime.insecure` says so.
"""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from riskmpc.config import RuntimeConfig, ScenarioConfig
from riskmpc.runtime.transport import session_config

__all__ = [
    "WORLD",
    "access_control",
    "check_endpoints",
    "check_security",
    "common_name",
    "make_certificates",
    "run_session_config",
    "secure",
]

WORLD = "world"  # the world process's name among the certificates
_CN_PREFIX = "riskmpc-"
# What every subject may do besides its own puts: declare subscribers and liveliness (ROS 2's
# graph), and send anything out (each receiver checks what it lets in).
_DECLARATIONS = [
    "declare_subscriber",
    "declare_queryable",
    "declare_liveliness_subscriber",
    "liveliness_token",
    "liveliness_query",
    "query",
    "reply",
]


def common_name(name: str) -> str:
    """The certificate common name of a process: `world` or an agent id."""
    return _CN_PREFIX + name


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a host name other than localhost: it may resolve anywhere


def check_endpoints(listen: str, connect: Sequence[str], runtime: RuntimeConfig) -> None:
    """Refuse endpoints that do not fit the run's security settings.

    Raises:
        ValueError: With TLS, an endpoint that is not tls/HOST:PORT (or without it, one that
            is); without TLS, listening off loopback unless `runtime.insecure`.
    """
    scheme = "tls" if runtime.tls_dir else "tcp"
    for endpoint in (listen, *connect):
        if endpoint.split("/", 1)[0] != scheme:
            why = "runtime.tls_dir is set" if runtime.tls_dir else "runtime.tls_dir is not set"
            raise ValueError(f"endpoint {endpoint}: {why}, so every endpoint is {scheme}/HOST:PORT")
    host = listen.split("/", 1)[1].rsplit(":", 1)[0]
    if not runtime.tls_dir and not runtime.insecure and not _loopback(host):
        raise ValueError(
            f"listen {listen}: off loopback every process must authenticate; set "
            "runtime.tls_dir to a folder of `riskmpc certs`, or allow an open port with "
            "--insecure (runtime.insecure)"
        )


def check_security(scenario: ScenarioConfig, names: Sequence[str]) -> None:
    """Before a run starts: the listen host fits the settings and, with TLS, every named
    process has its certificate and key (a clear error here, not a hung child later)."""
    runtime = scenario.runtime
    scheme = "tls" if runtime.tls_dir else "tcp"
    check_endpoints(f"{scheme}/{runtime.listen_host}:0", [], runtime)
    if runtime.tls_dir:
        for name in names:
            _files(Path(runtime.tls_dir), name)


def _files(folder: Path, name: str) -> dict[str, str]:
    files = {"ca": folder / "ca.pem", "cert": folder / f"{name}.pem", "key": folder / f"{name}.key"}
    missing = [str(p) for p in files.values() if not p.is_file()]
    if missing:
        raise ValueError(
            f"runtime.tls_dir: {', '.join(missing)} not found (`riskmpc certs` writes them)"
        )
    return {k: str(p.resolve()) for k, p in files.items()}


def access_control(run: str, agents: Sequence[str]) -> dict[str, Any]:
    """Zenoh's `access_control` section of a run: which common name may put which keys."""
    rules = [
        {
            "id": "declarations",
            "messages": _DECLARATIONS,
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": ["**"],
        },
        {
            "id": "out",
            "messages": ["put", "delete"],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": ["**"],
        },
        {
            "id": f"puts-{WORLD}",
            "messages": ["put"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [f"riskmpc/{run}/*/odom", "*/riskmpc/*/odom/**", "*/tf/**"],
        },
    ]
    subjects: list[dict[str, Any]] = [
        {"id": "everyone"},
        {"id": WORLD, "cert_common_names": [common_name(WORLD)]},
    ]
    policies = [
        {"rules": ["declarations", "out"], "subjects": ["everyone"]},
        {"rules": [f"puts-{WORLD}"], "subjects": [WORLD]},
    ]
    for agent in agents:
        rules.append(
            {
                "id": f"puts-{agent}",
                "messages": ["put"],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": [f"riskmpc/{run}/{agent}/**", f"*/riskmpc/{agent}/**"],
            }
        )
        subjects.append({"id": f"agent-{agent}", "cert_common_names": [common_name(agent)]})
        policies.append({"rules": [f"puts-{agent}"], "subjects": [f"agent-{agent}"]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def secure(config: Any, runtime: RuntimeConfig, name: str, run: str, agents: Sequence[str]) -> None:
    """Put mutual TLS with process `name`'s certificate and the run's ACL into a Zenoh config
    (nothing without `runtime.tls_dir`)."""
    if not runtime.tls_dir:
        return
    files = _files(Path(runtime.tls_dir), name)
    tls = {
        "root_ca_certificate": files["ca"],
        "listen_private_key": files["key"],
        "listen_certificate": files["cert"],
        "connect_private_key": files["key"],
        "connect_certificate": files["cert"],
        "enable_mtls": True,
        "verify_name_on_connect": False,
    }
    config.insert_json5("transport/link/tls", json.dumps(tls))
    config.insert_json5("access_control", json.dumps(access_control(run, agents)))


def run_session_config(
    listen: str, connect: Sequence[str], scenario: ScenarioConfig, name: str, run: str
) -> Any:
    """The Zenoh config of process `name` (`WORLD` or an agent id) of run `run` (its key
    prefix): endpoints checked (`check_endpoints`), TLS and the ACL if `runtime.tls_dir`."""
    runtime = scenario.runtime
    check_endpoints(listen, connect, runtime)
    config = session_config(listen, list(connect), runtime.max_message_bytes)
    secure(config, runtime, name, run, [a.id for a in scenario.agents])
    return config


def make_certificates(
    folder: str | os.PathLike[str], names: Sequence[str], days: int = 365
) -> list[Path]:
    """Write a CA (`ca.pem`; its key is not kept) and a certificate and key per process name
    (`<name>.pem`, `<name>.key`, common name `riskmpc-<name>`), EC P-256, valid `days` days.

    Returns:
        The written paths. Raises FileExistsError if the folder already holds a CA.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    out = Path(folder)
    if (out / "ca.pem").exists():
        raise FileExistsError(f"{out}/ca.pem exists: certificates of another CA would not join")
    out.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.UTC)
    start, end = now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=days)

    def named(cn: str) -> Any:
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])

    def builder(subject: Any, issuer: Any, key: Any) -> Any:
        return (
            x509.CertificateBuilder()
            .subject_name(subject)
            .issuer_name(issuer)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start)
            .not_valid_after(end)
        )

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = named("riskmpc run CA")
    ca = (
        builder(ca_name, ca_name, ca_key)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .sign(ca_key, hashes.SHA256())
    )
    written = [out / "ca.pem"]
    written[0].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    usage = x509.ExtendedKeyUsage(
        [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
    )
    for name in names:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (
            builder(named(common_name(name)), ca_name, key)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(usage, critical=False)
            .add_extension(x509.SubjectAlternativeName([x509.DNSName("localhost")]), critical=False)
            .sign(ca_key, hashes.SHA256())
        )
        key_file = out / f"{name}.key"
        fd = os.open(key_file, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(
                key.private_bytes(
                    serialization.Encoding.PEM,
                    serialization.PrivateFormat.PKCS8,
                    serialization.NoEncryption(),
                )
            )
        (out / f"{name}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        written += [out / f"{name}.pem", key_file]
    return written
