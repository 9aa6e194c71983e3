"""Ray for a sweep: imported only when a sweep runs, its usage report off, started in this
process or joined to a running cluster.

Importing this module sets :data:`TELEMETRY_ENV` in ``os.environ``: ``ray start`` and
``ray.init`` send a usage report to an outside server otherwise.  Ray itself is imported only
when a sweep runs (:func:`import_ray`), so the package works without the ``sweep`` extra.
:func:`connect` starts Ray here or joins a cluster, at an address :func:`check_address`
allows.
"""

from __future__ import annotations

import ipaddress
import os
import re
from typing import Any

TELEMETRY_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_USAGE_STATS_REPORT_URL": "http://127.0.0.1:1/",
}
"""Set before Ray starts: usage stats off, and the report URL a closed loopback port, because
``ray start --head`` sends a usage request even with ``--disable-usage-stats`` (Ray 2.60)."""

os.environ.update(TELEMETRY_ENV)

INSTALL_HINT = 'pip install -e ".[sweep]"'
"""How to install what a sweep needs (Ray Tune), quoted in the error when it is missing."""


class RayMissing(ImportError):
    """Ray Tune is not installed."""


def import_ray() -> tuple[Any, Any]:
    """``(ray, ray.tune)``; :class:`RayMissing` saying how to install them if absent."""
    try:
        import ray
        from ray import tune
    except ImportError as err:
        raise RayMissing(
            f"Ray Tune is not installed ({err}); sweeps need it: {INSTALL_HINT}"
        ) from None
    return ray, tune


_ADDRESS = re.compile(r"(ray://)?[A-Za-z0-9._\-\[\]:]+:\d{1,5}")


def check_address(address: str, node_ip_address: str | None = None) -> None:
    """``ValueError`` unless ``address`` is ``"local"``, ``"auto"``, ``HOST:PORT`` or
    ``ray://HOST:PORT``, and ``node_ip_address`` is given only with ``"local"``."""
    if address not in ("local", "auto") and not _ADDRESS.fullmatch(address):
        raise ValueError(
            f"address {address[:100]!r} is not allowed; expected local, auto, HOST:PORT or "
            "ray://HOST:PORT"
        )
    if node_ip_address is not None:
        if address != "local":
            raise ValueError("node_ip_address is for a local Ray; a cluster's nodes chose theirs")
        try:
            ipaddress.ip_address(node_ip_address)
        except ValueError:
            raise ValueError(
                f"node_ip_address {node_ip_address[:100]!r} is not an IP address"
            ) from None


def connect(address: str, *, node_ip_address: str | None = None) -> Any:
    """Start Ray in this process (``"local"``: as many CPUs as the machine has, no dashboard)
    or join a running cluster (``"auto"``, ``HOST:PORT`` or ``ray://HOST:PORT``); return the
    ``ray`` module.  ``node_ip_address`` (local only) is the address Ray's processes talk on
    (default Ray's choice, the machine's network address; ``127.0.0.2`` keeps it on loopback,
    Ray 2.60 replaces ``127.0.0.1`` by the network address)."""
    check_address(address, node_ip_address)
    ray, _ = import_ray()
    if address == "local":
        ray.init(
            address="local",
            num_cpus=os.cpu_count(),
            include_dashboard=False,
            log_to_driver=False,
            _node_ip_address=node_ip_address,
        )
    else:
        ray.init(address=address, log_to_driver=False)
    return ray
