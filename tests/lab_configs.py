"""The shipped lab configs (``daemons/systemd/{left,right}.toml``) installed as a lab installs them.

They point at ``/etc/wamcell/ring`` for the ring's credentials; :func:`install` makes those with
the documented command (``wamcell-ring-keys DIR --san 192.168.1.10``, here ``shm_ring.keys.main``)
into a temporary folder and writes a copy of the config that points there instead -- the one
change a test makes to the shipped file.
"""

from __future__ import annotations

from pathlib import Path

from shm_ring import keys

SHIPPED = Path(__file__).resolve().parents[1] / "daemons" / "systemd"
LAB_KEYS = "/etc/wamcell/ring"


def install(tmp_path: Path, side: str, *, make_keys: bool = True) -> Path:
    """``tmp_path/<side>.toml``: the shipped config with its credentials in ``tmp_path/ring``."""
    ring = tmp_path / "ring"
    if make_keys and not (ring / keys.USERS).exists():
        assert keys.main([str(ring), "--san", "192.168.1.10"]) == 0
    text = (SHIPPED / f"{side}.toml").read_text()
    assert LAB_KEYS in text, f"the shipped {side}.toml no longer names {LAB_KEYS}"
    out = tmp_path / f"{side}.toml"
    out.write_text(text.replace(LAB_KEYS, str(ring)))
    return out
